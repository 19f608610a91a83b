#!/usr/bin/env bash
# Missions on impaired links, one per (link, QoS variant), run in real time with deploy/bench.sh
# and tabulated (sweep.md, sweep.json): keyframes delivered, keyframe pose transit (median, p95,
# max, and the p95 of the first and last 60 s), cloud transit and clouds dropped and coarsened,
# bytes on the wire, losses, swarm ATE and its ratio to the clean run. Every link impairs every
# process's outgoing datagrams inside Fast DDS (robot_node --help, --link), with loss per
# 1500-byte radio frame. docs/QOS.md reads the results.
#
# Usage: deploy/qos-sweep.sh [SCENARIO] [--study] [--runs LIST] [--netns] [--duration S]
#                            [--data DIR] [--out DIR]
#   SCENARIO     default ugv3_campus
#   (default)    the link grid with the shipped QoS over the whole scenario: loss 0, 5 and 20 %
#                (and 20 % in bursts), delay 50 and 200 ms, rate 1 Mbit/s and 256 kbit/s per
#                process, and all of 20 % loss, 200 ms and 256 kbit/s together (about 6 min each)
#   --study      the QoS study instead: each QoS variant (the shipped QoS with one setting
#                changed) on the links where it matters, 60 s of data per run
#   --runs LIST  comma-separated LINK.VARIANT names instead of either list (see LINK and VARIANT)
#   --netns      also the rate cap enforced by the kernel (deploy/netns/run.sh: namespaces, veth
#                and tbf; needs root): rate40 with and without the flow controller
#   --duration S seconds of data per run (0 = all)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
usage() { sed -n '2,20p' "$0" | sed 's/^# \{0,1\}//'; }

# The grid of the issue: each impairment alone, then all the worst together.
GRID="clean.shipped,loss5.shipped,loss20.shipped,burst20.shipped,delay50.shipped,delay200.shipped,\
rate1M.shipped,rate256k.shipped,worst.shipped"
# The QoS study: each run answers what one QoS setting does on one kind of link.
STUDY="clean.shipped,clean.noflow,clean.frag64k,loss5.shipped,loss5.frag64k,loss5.hb3s,loss10.shipped,\
loss10.frag64k,burst.shipped,burst.frag64k,burst.hb3s,delay.shipped,rate40.shipped,rate40.noflow,rate40.flow30,\
rate40.frag64k"
SCENARIO=ugv3_campus RUNS="" DURATION=""
NETNS=0 DATA="${COLRIO_DATA:-$ROOT/out/data}" OUT="$ROOT/out/qos-sweep"
STUDY_MODE=0
while [ $# -gt 0 ]; do
  case "$1" in
    --study) STUDY_MODE=1; shift ;;
    --duration) DURATION="$2"; shift 2 ;;
    --runs) RUNS="$2"; shift 2 ;;
    --netns) NETNS=1; shift ;;
    --data) DATA="$2"; shift 2 ;;
    --out) OUT="$2"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    -*) echo "qos-sweep: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    *) SCENARIO="$1"; shift ;;
  esac
done
if [ "$STUDY_MODE" = 1 ]; then RUNS="${RUNS:-$STUDY}"; DURATION="${DURATION:-60}"
else RUNS="${RUNS:-$GRID}"; DURATION="${DURATION:-0}"; fi

# The links. mtu=1500B on every one, the clean link included, so that each counts its bytes on
# the wire and a datagram larger than a frame is lost when any of its frames is (IP fragmentation).
declare -A LINK=(
  [clean]="mtu=1500B"
  [loss20]="loss=0.2,mtu=1500B,seed=1"
  [burst20]="burst=0.0625:0.25,mtu=1500B,seed=1"   # 20 % of frames, in bursts of 4 on average
  [delay50]="delay=50ms,mtu=1500B"
  [delay200]="delay=200ms,mtu=1500B"
  [rate1M]="rate=1Mbit/s,mtu=1500B"
  [rate256k]="rate=256kbit/s,mtu=1500B"
  [worst]="loss=0.2,delay=200ms,rate=256kbit/s,mtu=1500B,seed=1"
  [loss5]="loss=0.05,mtu=1500B,seed=1"
  [loss10]="loss=0.1,mtu=1500B,seed=1"
  [burst]="burst=0.01:0.25,mtu=1500B,seed=1"
  [delay]="delay=50ms,jitter=20ms,mtu=1500B,seed=1"
  [rate40]="rate=40kB/s,queue=64kB,mtu=1500B,seed=1"
)
# The QoS variants: qos_variant.py settings (or bench options), each one change from the shipped QoS.
declare -A VARIANT=(
  [shipped]=""
  [frag64k]="max_message_size=65500"   # Fast DDS's default: a keyframe in one UDP datagram
  [hb3s]="heartbeat_ms=3000"           # Fast DDS's default heartbeat period
  [hb500]="heartbeat_ms=500"           # heartbeat period above a 400 ms round trip
  [nack400]="nack_suppression_ms=400"  # NACKs of a sample younger than a 400 ms round trip ignored
  [noflow]="--keyframe-rate 0"         # keyframe writer without its flow controller
  [flow30]="--keyframe-rate 30"        # flow controller at 30 kB/s instead of the shipped 60
  [flow24]="--keyframe-rate 24"        # budget below a 256 kbit/s (32 kB/s) link, its overhead included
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
