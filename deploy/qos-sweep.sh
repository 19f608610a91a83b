#!/usr/bin/env bash
# QoS experiments on impaired links: runs the same mission (deploy/bench.sh, real time) once per
# link and QoS variant, then tabulates keyframe delivery, transit time, bytes on the wire and
# losses per run (sweep.md, sweep.json). Every link impairs every process's outgoing datagrams
# inside Fast DDS (robot_node --help, --link), with loss per 1500-byte radio frame; each QoS variant
# is the shipped QoS with one setting changed. docs/QOS.md reads the results.
#
# Usage: deploy/qos-sweep.sh [--runs LIST] [--netns] [--scenario NAME] [--duration S]
#                            [--data DIR] [--out DIR]
#   --runs LIST    comma-separated LINK.VARIANT names (default: the list in RUNS below)
#                  links: clean, loss5, burst, delay, rate40; variants: shipped, frag64k, hb3s,
#                  noflow, flow30
#   --netns        also rate40.shipped and rate40.noflow with the cap enforced by the kernel
#                  (deploy/netns/run.sh: namespaces, veth and tbf; needs root)
#   --duration S   seconds of data per run (default 60; a run takes about that plus 40 s)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
usage() { sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; }

# Each run answers one question: what one QoS setting does on one kind of link.
RUNS="clean.shipped,clean.noflow,clean.frag64k,loss5.shipped,loss5.frag64k,loss5.hb3s,burst.shipped,\
burst.frag64k,burst.hb3s,delay.shipped,rate40.shipped,rate40.noflow,rate40.flow30,rate40.frag64k"
SCENARIO=ugv3_campus DURATION=60
NETNS=0 DATA="${COLRIO_DATA:-$ROOT/out/data}" OUT="$ROOT/out/qos-sweep"
while [ $# -gt 0 ]; do
  case "$1" in
    --scenario) SCENARIO="$2"; shift 2 ;;
    --duration) DURATION="$2"; shift 2 ;;
    --runs) RUNS="$2"; shift 2 ;;
    --netns) NETNS=1; shift ;;
    --data) DATA="$2"; shift 2 ;;
    --out) OUT="$2"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) echo "qos-sweep: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done

# The links. mtu=1500B on every one, the clean link included, so that each counts its bytes on
# the wire and a datagram larger than a frame is lost when any of its frames is (IP fragmentation).
declare -A LINK=(
  [clean]="mtu=1500B"
  [loss5]="loss=0.05,mtu=1500B,seed=1"
  [burst]="burst=0.01:0.25,mtu=1500B,seed=1"
  [delay]="delay=50ms,jitter=20ms,mtu=1500B,seed=1"
  [rate40]="rate=40kB/s,queue=64kB,mtu=1500B,seed=1"
)
# The QoS variants: qos_variant.py settings (or bench options), each one change from the shipped QoS.
declare -A VARIANT=(
  [shipped]=""
  [frag64k]="max_message_size=65500"   # Fast DDS's default: a keyframe in one UDP datagram
  [hb3s]="heartbeat_ms=3000"           # Fast DDS's default heartbeat period
  [noflow]="--keyframe-rate 0"         # keyframe writer without its flow controller
  [flow30]="--keyframe-rate 30"        # flow controller at 30 kB/s instead of the shipped 60
)
for run in ${RUNS//,/ }; do
  l="${run%%.*}" v="${run#*.}"
  [ -n "${LINK[$l]+x}" ] || { echo "qos-sweep: run '$run': unknown link '$l' (see --help)" >&2; exit 2; }
  [ -n "${VARIANT[$v]+x}" ] || { echo "qos-sweep: run '$run': unknown variant '$v' (see --help)" >&2; exit 2; }
done

mkdir -p "$OUT"
runs=()
total=$(( $(tr ',' '\n' <<< "$RUNS" | grep -c .) + 2 * NETNS ))
run_one() {  # run_one NAME LINK_NAME VARIANT_NAME [netns]
  local name="$1" link="$2" variant="$3" netns="${4:-}"
  local args=(--duration "$DURATION" --rate-factor 1 --data "$DATA" --out "$OUT/$name")
  local setting="${VARIANT[$variant]}"
  if [[ "$setting" == --* ]]; then
    read -r -a extra <<< "$setting"; args+=("${extra[@]}")
  elif [ -n "$setting" ]; then
    python3 "$ROOT/deploy/tools/qos_variant.py" --base "$ROOT/qos/colrio_profiles.xml" --out "$OUT/$name.xml" $setting
    args+=(--profiles "$OUT/$name.xml")
  fi
  echo "qos-sweep: [$(( ${#runs[@]} + 1 ))/$total] $name: link '${LINK[$link]}'${netns:+ (rate by the kernel)}, QoS $variant" >&2
  if [ -n "$netns" ]; then
    # The same link, with the rate cap moved from the impairment layer to tbf in the kernel.
    "$ROOT/deploy/netns/run.sh" --rate 320kbit --limit 64000 "$SCENARIO" --link "mtu=1500B" "${args[@]}" \
      > "$OUT/$name.log" 2>&1 || { echo "qos-sweep: $name failed, see $OUT/$name.log" >&2; return 1; }
  else
    "$ROOT/deploy/bench.sh" "$SCENARIO" --link "${LINK[$link]}" "${args[@]}" > "$OUT/$name.log" 2>&1 \
      || { echo "qos-sweep: $name failed, see $OUT/$name.log" >&2; return 1; }
  fi
  printf '%s\t%s\t%s\t%s\n' "$name" "${LINK[$link]}${netns:+ + kernel tbf 40 kB/s}" "$variant" "${setting:-shipped}" \
    >> "$OUT/runs.tsv"
  runs+=("$name")
}

: > "$OUT/runs.tsv"
failed=0
for run in ${RUNS//,/ }; do run_one "$run" "${run%%.*}" "${run#*.}" || failed=1; done
if [ "$NETNS" = 1 ]; then
  run_one "rate40-kernel.shipped" rate40 shipped netns || failed=1
  run_one "rate40-kernel.noflow" rate40 noflow netns || failed=1
fi
python3 "$ROOT/deploy/tools/qos_sweep_report.py" "$OUT" || failed=1
exit $failed
