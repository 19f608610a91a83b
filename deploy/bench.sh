#!/usr/bin/env bash
# Headless mission run: builds if needed, simulates the scenario's dataset if missing, runs a
# central_server and one robot_node per robot as separate processes over DDS, shows progress,
# stops everything cleanly (also on Ctrl-C), evaluates, and writes report.json, report.md and SVG
# plots into the output directory, and the server's recording of the mission for Foxglove
# (server/mission.mcap). Exits non-zero with a message when any process failed.
#
# Usage: deploy/bench.sh SCENARIO [--no-uwb] [--no-loops] [--robots N] [--duration S]
#                        [--profile udp|shm_udp] [--link SPEC] [--rate-factor F] [--ablation]
#                        [--profiles XML] [--keyframe-rate KBPS] [--cloud-step M] [--netns PREFIX]
#                        [--security] [--feedback] [--realism hard] [--data DIR] [--out DIR]
#   SCENARIO      name under deploy/scenarios (ugv3_campus, uav10_rings, tunnel3, archway3, park4, ...) or a YAML path
#   --robots N    only the first N robots of the scenario
#   --duration S  only the first S seconds of data (the dataset is simulated for that long if missing)
#   --link SPEC   link impairment for every process (robot_node --help lists the syntax)
#   --ablation    three runs side by side: front end only, with loop closures, full system with UWB
#   --profiles, --keyframe-rate, --cloud-step   passed to the processes (see their --help)
#   --netns P     run the server in network namespace Psrv and robot i in Pr<i> (deploy/netns/run.sh)
#   --security    DDS-Security on every process, with certificates made once in DATA/security (docs/SECURITY.md)
#   --feedback    the server's corrections go back into the robots' odometry (robot_node --feedback)
#   --realism P   simulate the scenario with the realism preset P (hard: clock offset, extrinsic and
#                 IMU errors, people and vehicles, porous crowns, vibration; docs/DATASET.md), into
#                 its own dataset NAME_P
#   --data DIR    where datasets live (default: $COLRIO_DATA or <repo>/out/data)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
usage() { sed -n '2,24p' "$0" | sed 's/^# \{0,1\}//'; }

[ $# -ge 1 ] || { usage >&2; exit 2; }
case "$1" in -h|--help) usage; exit 0 ;; esac
SCENARIO="$1"; shift
LOOPS=1 UWB=1 ROBOTS=0 DURATION=0 PROFILE=udp LINK="" RATE=0 ABLATION=0 PROFILES="" KF_RATE="" STEP="" NETNS="" SECURITY=0 FEEDBACK=0 REALISM=""
DATA="${COLRIO_DATA:-$ROOT/out/data}" OUT=""
while [ $# -gt 0 ]; do
  case "$1" in
    --no-uwb) UWB=0; shift ;;
    --no-loops) LOOPS=0; shift ;;
    --robots) ROBOTS="$2"; shift 2 ;;
    --duration) DURATION="$2"; shift 2 ;;
    --profile) PROFILE="$2"; shift 2 ;;
    --link) LINK="$2"; shift 2 ;;
    --rate-factor) RATE="$2"; shift 2 ;;
    --ablation) ABLATION=1; shift ;;
    --profiles) PROFILES="$2"; shift 2 ;;
    --keyframe-rate) KF_RATE="$2"; shift 2 ;;
    --cloud-step) STEP="$2"; shift 2 ;;
    --netns) NETNS="$2"; shift 2 ;;
    --security) SECURITY=1; shift ;;
    --feedback) FEEDBACK=1; shift ;;
    --realism) REALISM="$2"; shift 2 ;;
    --data) DATA="$2"; shift 2 ;;
    --out) OUT="$2"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) echo "bench: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
if [ -f "$SCENARIO" ]; then SCENARIO_FILE="$SCENARIO"; NAME="$(basename "$SCENARIO" .yaml)"
else SCENARIO_FILE="$ROOT/deploy/scenarios/$SCENARIO.yaml"; NAME="$SCENARIO"; fi
[ -f "$SCENARIO_FILE" ] || { echo "bench: no scenario '$SCENARIO' (looked for $SCENARIO_FILE)" >&2; exit 2; }
case "$REALISM" in ""|hard|none) ;; *) echo "bench: unknown realism preset '$REALISM' (hard, none)" >&2; exit 2 ;; esac
[ -n "$REALISM" ] && NAME="${NAME}_$REALISM"
OUT="${OUT:-$ROOT/out/bench/$NAME}"

BUILD="${BUILD_DIR:-$ROOT/build}"
"$ROOT/deploy/build.sh" --target central_server robot_node colrio_sim_cli colrio_eval_cli colrio_plot_cli >/dev/null \
  || { echo "bench: build failed" >&2; exit 1; }

# The dataset: simulated once per scenario (and duration), then reused.
DATASET="$DATA/$NAME"; [ "$DURATION" != 0 ] && DATASET="$DATA/${NAME}_${DURATION}s"
if [ ! -f "$DATASET/dataset.yaml" ]; then
  echo "bench: simulating $NAME into $DATASET" >&2
  sim_args=(--scenario "$SCENARIO_FILE" --out "$DATASET")
  [ "$DURATION" != 0 ] && sim_args+=(--duration "$DURATION")
  [ -n "$REALISM" ] && sim_args+=(--realism "$REALISM")
  "$BUILD/deploy/tools/colrio_sim" "${sim_args[@]}" || { echo "bench: simulation failed" >&2; exit 1; }
fi
ALL_ROBOTS=$(grep -c '^  - id:' "$DATASET/dataset.yaml" || true)
[ "$ROBOTS" = 0 ] && ROBOTS=$ALL_ROBOTS
[ "$ROBOTS" -le "$ALL_ROBOTS" ] || { echo "bench: $NAME has $ALL_ROBOTS robots, not $ROBOTS" >&2; exit 2; }

# Certificates for every robot of the dataset, made once (make-certs.sh only adds what is missing).
SECURITY_DIR="$DATA/security"
if [ "$SECURITY" = 1 ]; then
  bash "$ROOT/deploy/security/make-certs.sh" "$SECURITY_DIR" --robots "$ALL_ROBOTS" > /dev/null \
    || { echo "bench: deploy/security/make-certs.sh failed" >&2; exit 1; }
fi

# shellcheck source=deploy/mission.sh
source "$ROOT/deploy/mission.sh"
trap 'echo; echo "bench: interrupted, stopping every process" >&2; stop_all; exit 130' INT TERM

# One mission: run_mission DIR LOOPS UWB
run_mission() {
  local dir="$1" loops="$2" uwb="$3"
  rm -rf "$dir" && mkdir -p "$dir"
  reserve_domain || { echo "bench: no free DDS domain (lock files /tmp/colrio-dds-domain-*.lock)" >&2; exit 1; }
  local domain=$DOMAIN
  local common=(--domain "$domain" --transport "$PROFILE")
  [ -n "$LINK" ] && common+=(--link "$LINK")
  [ -n "$PROFILES" ] && common+=(--profiles "$PROFILES")
  [ "$SECURITY" = 1 ] && common+=(--security "$SECURITY_DIR")
  local in_server=() in_robot=()
  [ -n "$NETNS" ] && in_server=(ip netns exec "${NETNS}srv")
  local server_args=("${common[@]}" --out "$dir/server" --dataset "$DATASET" --max-robots "$ALL_ROBOTS"
                     --record "$dir/server/mission.mcap")
  [ "$loops" = 0 ] && server_args+=(--no-loops)
  [ "$uwb" = 0 ] && server_args+=(--no-uwb)
  echo "bench: $NAME, $ROBOTS robots, loops $loops, uwb $uwb, profile $PROFILE, domain $domain -> $dir" >&2
  "${in_server[@]}" "$BUILD/central_server/central_server" "${server_args[@]}" 2> "$dir/server.log" &
  local server=$!
  pids=("$server")
  local r
  for ((r = 0; r < ROBOTS; r++)); do
    local robot_args=("${common[@]}" --robot-id "$r" --dataset "$DATASET" --out "$dir/robot$r" --rate-factor "$RATE")
    [ "$DURATION" != 0 ] && robot_args+=(--duration "$DURATION")
    [ -n "$KF_RATE" ] && robot_args+=(--keyframe-rate-kBps "$KF_RATE")
    [ -n "$STEP" ] && robot_args+=(--cloud-step "$STEP")
    [ "$FEEDBACK" = 1 ] && robot_args+=(--feedback)
    [ -n "$NETNS" ] && in_robot=(ip netns exec "${NETNS}r$r")
    "${in_robot[@]}" "$BUILD/robot_node/robot_node" "${robot_args[@]}" 2> "$dir/robot$r.log" &
    pids+=($!)
  done
  local robot_dirs=()
  for ((r = 0; r < ROBOTS; r++)); do robot_dirs+=("$dir/robot$r"); done
  mission_wait "$dir" "${robot_dirs[@]}"
  mission_stop "$dir" "${robot_dirs[@]}"
  python3 "$ROOT/deploy/tools/bench_report.py" --dataset "$DATASET" --run "$dir" --robots "$ROBOTS" \
    --eval "$BUILD/deploy/tools/colrio_eval" --loops "$loops" --uwb "$uwb" \
    || { echo "bench: report failed" >&2; exit 1; }
}

if [ "$ABLATION" = 1 ]; then
  run_mission "$OUT/front_end" 0 0
  run_mission "$OUT/loops" 1 0
  run_mission "$OUT/full" 1 1
  python3 "$ROOT/deploy/tools/bench_report.py" --ablation "$OUT" || { echo "bench: ablation report failed" >&2; exit 1; }
else
  run_mission "$OUT" "$LOOPS" "$UWB"
fi
