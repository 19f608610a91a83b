#!/usr/bin/env bash
# The main job: installs dependencies, builds, then runs a central server and three robots as
# separate processes over DDS, waits until every keyframe has arrived, stops everything cleanly
# and prints the delivery report. Usage: deploy/demo.sh [--robots N] [--keyframes K] [--out DIR]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
ROBOTS=3
KEYFRAMES=100
OUT="$ROOT/out/demo"
while [ $# -gt 0 ]; do
  case "$1" in
    --robots) ROBOTS="$2"; shift 2 ;;
    --keyframes) KEYFRAMES="$2"; shift 2 ;;
    --out) OUT="$2"; shift 2 ;;
    -h|--help) sed -n '2,4p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "demo: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done

"$ROOT/deploy/install-deps.sh"
"$ROOT/deploy/build.sh" --target central_server robot_node
BUILD="${BUILD_DIR:-$ROOT/build}"
DOMAIN=$(( (RANDOM % 200) + 20 ))
rm -rf "$OUT" && mkdir -p "$OUT"

pids=()
cleanup() { for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap 'echo "demo: interrupted" >&2; cleanup; exit 130' INT TERM

echo "demo: DDS domain $DOMAIN, $ROBOTS robots x $KEYFRAMES keyframes, output in $OUT"
"$BUILD/central_server/central_server" --domain "$DOMAIN" --out "$OUT/server" --max-robots "$ROBOTS" \
  2> "$OUT/server.log" &
server=$!
for ((r = 0; r < ROBOTS; r++)); do
  "$BUILD/robot_node/robot_node" --robot-id "$r" --domain "$DOMAIN" --robots "$ROBOTS" \
    --keyframes "$KEYFRAMES" --out "$OUT/robot$r" 2> "$OUT/robot$r.log" &
  pids+=($!)
done

expected=$((ROBOTS * KEYFRAMES))
start=$SECONDS
while :; do
  got=$(( $(wc -l < "$OUT/server/keyframes.csv" 2>/dev/null || echo 1) - 1 ))
  [ "$got" -lt 0 ] && got=0
  printf '\rdemo: %d/%d keyframes at the server, %ds' "$got" "$expected" $((SECONDS - start)) >&2
  [ "$got" -ge "$expected" ] && break
  if ! kill -0 "$server" 2>/dev/null; then echo; echo "demo: central_server died; see $OUT/server.log" >&2; cleanup; exit 1; fi
  if [ $((SECONDS - start)) -gt $((KEYFRAMES / 5 + 120)) ]; then
    echo; echo "demo: timed out waiting for keyframes; see $OUT/*.log" >&2; cleanup; kill -TERM "$server"; exit 1
  fi
  sleep 1
done
echo >&2
kill -TERM "$server"; wait "$server" || { echo "demo: central_server failed on shutdown" >&2; cleanup; exit 1; }
cleanup

/usr/bin/env python3 - "$OUT/server/summary.json" "$ROBOTS" "$KEYFRAMES" <<'PY' || { echo "demo: report failed" >&2; exit 1; }
import json, sys
s = json.load(open(sys.argv[1])); robots, kfs = int(sys.argv[2]), int(sys.argv[3])
print(f"\n{'robot':>5} {'keyframes':>10} {'sessions':>8} {'ranges':>7}")
ok = True
for r in range(robots):
    e = s["robots"].get(str(r), {"keyframes": 0, "sessions": [], "ranges": 0})
    ok &= e["keyframes"] == kfs
    print(f"{r:>5} {e['keyframes']:>10} {len(e['sessions']):>8} {e['ranges']:>7}")
kb = sum(t["bytes_received"] for t in s["traffic"]) / 1e3
print(f"\nreceived {s['keyframes']} keyframes ({kb:.0f} kB), rejected: {s['rejected'] or 'none'}")
sys.exit(0 if ok else 1)
PY
echo "demo: trajectories in $OUT/server/robot_<id>.tum"
