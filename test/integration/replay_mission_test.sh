#!/usr/bin/env bash
# The real-data path end to end on simulated data: the two minutes of ugv3_campus that
# BenchMission ran natively (its dataset and run, kept in KEEP) exported as a rosbag2 bag in the
# S3E layout, replayed by deploy/replay.sh (colrio_bag robots, robot_node --bag, central_server
# --setup, the ground truth read back by ground_truth.py), and held against the native run: every
# robot sends the native run's keyframe count (within 1 %) and has its odometry ATE (within 10 %),
# the same robots join, and the swarm ATE is within 10 % of the native one (the server's schedule
# follows wall-clock time, so two runs of one mission differ a little).
set -euo pipefail
ROOT="$1" BUILD="$2" KEEP="$3"
work="$(mktemp -d /tmp/colrio_replay_mission_XXXXXX)"
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
[ -f "$KEEP/run/report.json" ] || fail "no native run in $KEEP (BenchMission.CampusReportIsCompleteAndBounded sets it up)"
dataset="$(ls -d "$KEEP"/data/ugv3_campus_*s | head -1)"

"$BUILD/deploy/tools/colrio_bag" export "$dataset" --rosbag2 "$work/campus_bag" > "$work/export.log" 2>&1 \
  || fail "export failed: $(cat "$work/export.log")"
"$BUILD/deploy/tools/colrio_bag" info "$work/campus_bag" --json > "$work/info.json" || fail "colrio_bag info failed"
# What a user runs first on a recording: the export holds what its setup says, with no problem.
"$BUILD/deploy/tools/colrio_bag" check "$work/campus_bag" --setup "$work/campus_bag/setup.yaml" > "$work/check.log" \
  || fail "colrio_bag check found problems in the export: $(cat "$work/check.log")"
BUILD_DIR="$BUILD" "$ROOT/deploy/replay.sh" "$work/campus_bag" --setup "$work/campus_bag/setup.yaml" \
  --gt "$work/campus_bag/ground_truth" --out "$work/replay" > "$work/replay.log" 2>&1 \
  || fail "replay.sh failed: $(tail -20 "$work/replay.log")"
for f in report.json report.md trajectories.svg; do [ -s "$work/replay/$f" ] || fail "no $f in the replay's output"; done
python3 - "$KEEP/run/report.json" "$work/replay/report.json" "$work/info.json" <<'PY' || fail "replay vs native: $(cat "$work/replay/report.md")"
import json, sys
native, replay, info = (json.load(open(f)) for f in sys.argv[1:4])
topics = {t["name"]: t for t in info["topics"]}
assert len(topics) == 9 and all(t["count"] > 0 for t in topics.values()), topics
print(f"native swarm ATE {native['swarm_ate_rmse_m']:.4f} m, replay {replay['swarm_ate_rmse_m']:.4f} m; "
      f"keyframes native {[r['keyframes_sent'] for r in native['robots']]}, replay {[r['keyframes_sent'] for r in replay['robots']]}")
assert replay["robots_aligned"] == native["robots_aligned"] == 3, (replay["robots_aligned"], native["robots_aligned"])
for n, r in zip(native["robots"], replay["robots"]):
    assert abs(r["keyframes_sent"] - n["keyframes_sent"]) <= 0.01 * n["keyframes_sent"], (n, r)
    assert r["keyframes_received"] == r["keyframes_sent"], r
    # The same samples reach the same front end, but not bit for bit: the bag's stamps are seconds
    # since the epoch, which a double holds to 0.24 us, and GICP amplifies such differences a
    # little over two minutes (robot 0: 0.0109 m native, 0.0106 m replayed).
    print(f"robot {r['robot']}: odometry ATE native {n['odometry_ate_rmse_m']:.5f} m, replay {r['odometry_ate_rmse_m']:.5f} m")
    assert abs(r["odometry_ate_rmse_m"] - n["odometry_ate_rmse_m"]) <= 0.1 * n["odometry_ate_rmse_m"], (n, r)
assert abs(replay["swarm_ate_rmse_m"] - native["swarm_ate_rmse_m"]) <= 0.1 * native["swarm_ate_rmse_m"], \
    (replay["swarm_ate_rmse_m"], native["swarm_ate_rmse_m"])
PY
echo "replay mission: $(grep -m1 'swarm ATE' "$work/replay/report.md")"
