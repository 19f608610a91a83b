#!/usr/bin/env bash
# Kernel-level cross-check of the link experiments: runs a mission (deploy/bench.sh) with the
# server and every robot in its own network namespace, each joined to a bridge by a veth link
# whose egress is shaped by a `tbf` rate limit, so the cap is enforced by the kernel rather than
# by the impairment layer inside Fast DDS (this kernel has no netem: loss and delay stay with
# --link). Needs root, iproute2 and tc. Everything it creates carries a per-run prefix and is
# removed on exit, also on Ctrl-C or failure; no traffic leaves the namespaces it creates.
#
# Usage: deploy/netns/run.sh [--rate RATE] [--burst BYTES] [--limit BYTES] [--robots N]
#                            SCENARIO [deploy/bench.sh options...]
#   --rate RATE    tbf rate per node in tc's units, e.g. 320kbit (= 40 kB/s); default: no shaping
#   --burst BYTES  tbf bucket (default 3000: two full frames)
#   --limit BYTES  tbf queue (default 64000)
#   --robots N     robots to run (default: every robot of the scenario's dataset, needs --duration
#                  or an existing dataset to count them; give N to be sure)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
usage() { sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; }

RATE="" BURST=3000 LIMIT=64000 ROBOTS=""
while [ $# -gt 0 ]; do
  case "$1" in
    --rate) RATE="$2"; shift 2 ;;
    --burst) BURST="$2"; shift 2 ;;
    --limit) LIMIT="$2"; shift 2 ;;
    --robots) ROBOTS="$2"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) break ;;
  esac
done
[ $# -ge 1 ] || { usage >&2; exit 2; }
SCENARIO="$1"; shift
[ "$(id -u)" = 0 ] || { echo "netns: needs root (network namespaces, veth, tc)" >&2; exit 2; }
command -v ip >/dev/null && command -v tc >/dev/null || { echo "netns: needs iproute2 (ip, tc)" >&2; exit 2; }
if [ -z "$ROBOTS" ]; then
  scenario_file="$SCENARIO"; [ -f "$scenario_file" ] || scenario_file="$ROOT/deploy/scenarios/$SCENARIO.yaml"
  [ -f "$scenario_file" ] || { echo "netns: no scenario '$SCENARIO'" >&2; exit 2; }
  ROBOTS=$(grep -c '^ *- *id:' "$scenario_file" || true)
  [ "$ROBOTS" -gt 0 ] || { echo "netns: cannot count the robots of '$SCENARIO'; give --robots N" >&2; exit 2; }
fi

# Names: P = c<pid>, namespaces Psrv, Pr<i> and the hub Phub holding bridge br0; interface names
# stay within the kernel's 15 characters.
P="c$$"
NODES=(srv)
for ((r = 0; r < ROBOTS; r++)); do NODES+=("r$r"); done

cleanup() {
  for n in "${NODES[@]}" hub; do ip netns del "$P$n" 2>/dev/null || true; done
}
trap cleanup EXIT
trap 'echo "netns: interrupted" >&2; exit 130' INT TERM

ip netns add "${P}hub"
ip -n "${P}hub" link add br0 type bridge
ip -n "${P}hub" link set br0 up
i=0
for n in "${NODES[@]}"; do
  ns="$P$n"
  ip netns add "$ns"
  ip -n "$ns" link set lo up
  # The pair is created in the node's namespace (no name clash with the host), then one end moves.
  ip -n "$ns" link add eth0 type veth peer name "h$i"
  ip -n "$ns" link set "h$i" netns "${P}hub"
  ip -n "${P}hub" link set "h$i" master br0
  ip -n "${P}hub" link set "h$i" up
  ip -n "$ns" addr add "10.77.0.$((i + 1))/24" dev eth0
  ip -n "$ns" link set eth0 up
  # DDS discovery is multicast; the bridge floods it to every node.
  ip -n "$ns" route add 224.0.0.0/4 dev eth0
  if [ -n "$RATE" ]; then
    tc -n "$ns" qdisc add dev eth0 root tbf rate "$RATE" burst "$BURST" limit "$LIMIT"
  fi
  i=$((i + 1))
done
echo "netns: ${#NODES[@]} namespaces (${P}srv, ${P}r0..${P}r$((ROBOTS - 1))) on bridge ${P}hub/br0," \
     "egress ${RATE:-unshaped}${RATE:+ (tbf burst $BURST B, limit $LIMIT B)}" >&2

status=0
"$ROOT/deploy/bench.sh" "$SCENARIO" --robots "$ROBOTS" --netns "$P" "$@" || status=$?
if [ -n "$RATE" ]; then
  for n in "${NODES[@]}"; do
    echo "netns: $n: $(tc -n "$P$n" -s qdisc show dev eth0 | grep -o 'Sent [0-9]* bytes [0-9]* pkt (dropped [0-9]*, overlimits [0-9]*' | head -1)" >&2
  done
fi
exit $status
