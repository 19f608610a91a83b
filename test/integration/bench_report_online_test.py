#!/usr/bin/env python3
"""deploy/tools/bench_report.py's live world-pose figures: the online world ATE applies the swarm's
one alignment to what a robot published (interpolating the truth at its stamps), and the
correction latencies come from the corrections the robot applied."""
import math
import os
import sys
import tempfile

sys.path.insert(0, os.path.join(sys.argv[1], "deploy", "tools"))
import bench_report  # noqa: E402

# Truth at 10 Hz along x; the world frame is the truth turned 90 degrees and shifted by (5, -2, 1),
# so the alignment truth = R p + t maps it back.
truth = [(0.1 * k, (0.1 * k, 0.0, 0.0), (0, 0, 0, 1)) for k in range(101)]
R = [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]  # world -> truth
t = [2.0, 5.0, -1.0]
alignment = {"rotation": R, "translation": t, "scale": 1.0}


def in_world(p):  # the inverse of the alignment: R^T (p - t)
    d = [p[k] - t[k] for k in range(3)]
    return tuple(sum(R[r][c] * d[r] for r in range(3)) for c in range(3))


# Live poses between the truth's samples, 0.3 m off along the truth's y in the second half, and
# one stamp outside the truth (not counted).
live = []
for k in range(50):
    stamp = 0.05 + 0.2 * k
    p = (stamp, 0.3 if k >= 25 else 0.0, 0.0)
    live.append((stamp, in_world(p), (0, 0, 0, 1)))
live.append((50.0, (0.0, 0.0, 0.0), (0, 0, 0, 1)))
errors = bench_report.online_world_errors(truth, live, alignment)
assert len(errors) == 50, len(errors)
assert [t for t, _ in errors] == [p[0] for p in live[:50]], "each live pose's error at its stamp"
assert all(abs(e - (0.3 if k >= 25 else 0.0)) < 1e-9 for k, (_, e) in enumerate(errors)), errors
rmse = bench_report.rmse_of(errors)
assert abs(rmse - math.sqrt(0.5 * 0.09)) < 1e-9, rmse
assert bench_report.rmse_of([]) is None

# Which live poses are in the final world frame: those since the last entry, unless the robot left
# that stay (the server's world moved to other robots) and published nothing after rejoining.
stays = [(1.0, (0, 0, 0), (0, 0, 0, 1)), (2.0, (0, 0, 0), (0, 0, 0, 1)), (5.0, (0, 0, 0), (0, 0, 0, 1))]
assert bench_report.poses_in_final_world(stays, [], 0) == stays
assert bench_report.poses_in_final_world(stays, [1.0], 0) == stays
assert bench_report.poses_in_final_world(stays, [1.0, 5.0], 1) == stays[2:]
assert bench_report.poses_in_final_world(stays, [1.0], 1) == []
# A gap of more than 1 s in the truth is not bridged.
gapped = truth[:20] + truth[40:]
assert bench_report.online_world_errors(gapped, [(3.05, in_world((3.05, 0, 0)), (0, 0, 0, 1))], alignment) == []

with tempfile.TemporaryDirectory() as tmp:
    corrections, latency = os.path.join(tmp, "corrections.csv"), os.path.join(tmp, "correction_latency.csv")
    with open(corrections, "w") as f:
        f.write("robot_id,session_id,version,aligned,keyframe_index,result\n")
        for v, result in enumerate(["not_aligned", "applied", "applied", "stale", "applied", "unknown_keyframe"]):
            f.write(f"3,77,{v + 1},1,{v},{result}\n")
    with open(latency, "w") as f:
        f.write("keyframe_index,latency_ms\n4,900.0\n5,300.5\n6,600.0\n")
    latencies, applied, others = bench_report.correction_figures(corrections, latency)
    assert latencies == [300.5, 600.0, 900.0], latencies
    assert applied == 3, applied
    assert others == {"not_aligned": 1, "stale": 1, "unknown_keyframe": 1}, others
print("ok")
