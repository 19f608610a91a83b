#!/usr/bin/env python3
"""deploy/tools/bench_report.py with a ground truth of start and end poses only: the report gives each
robot's start-to-end error, independent of the frame its estimate is in."""
import json
import math
import os
import subprocess
import sys
import tempfile

ROOT = sys.argv[1]


def tum(path, poses):
    with open(path, "w") as f:
        for t, (x, y, z), yaw in poses:
            f.write(f"{t} {x} {y} {z} 0 0 {math.sin(yaw / 2)} {math.cos(yaw / 2)}\n")


def in_world(p, shift, turn):  # a pose (x, y, yaw) placed in a world frame turned and shifted
    x, y, yaw = p
    c, s = math.cos(turn), math.sin(turn)
    return (c * x - s * y + shift[0], s * x + c * y + shift[1], 0.0), yaw + turn


with tempfile.TemporaryDirectory() as tmp:
    run, truth = os.path.join(tmp, "run"), os.path.join(tmp, "truth")
    for d in (os.path.join(run, "server"), os.path.join(run, "robot0"), truth):
        os.makedirs(d)
    # Truth: the robot drives 10 m ahead and turns 90 degrees left; only the ends are surveyed.
    tum(os.path.join(truth, "robot_0.tum"), [(100.0, (0, 0, 0), 0.0), (110.0, (10, 0, 0), math.pi / 2)])
    # The server's estimate, in a world frame turned 30 degrees and shifted: it ends 0.5 m to the left
    # of the truth's end (in the start frame). The odometry's ends where the truth does.
    server, odometry = [], []
    for k in range(11):
        t = 100.0 + k
        xy = (k * 1.0, 0.05 * k, math.pi / 2 * k / 10)
        pos, yaw = in_world(xy, (5.0, -3.0), math.radians(30))
        server.append((t, pos, yaw))
        pos, yaw = in_world((k * 1.0, 0.0, math.pi / 2 * k / 10), (0.0, 0.0), 0.0)
        odometry.append((t, pos, yaw))
    tum(os.path.join(run, "server", "robot_0.tum"), server)
    tum(os.path.join(run, "robot0", "odometry.tum"), odometry)
    json.dump({"robots": {"0": {"aligned": True, "keyframes": 11}}}, open(os.path.join(run, "server", "summary.json"), "w"))
    json.dump({"keyframes_sent": 11}, open(os.path.join(run, "robot0", "done.json"), "w"))
    r = subprocess.run([sys.executable, os.path.join(ROOT, "deploy", "tools", "bench_report.py"), "--dataset", tmp,
                        "--truth", truth, "--name", "ends", "--run", run, "--robots", "1", "--eval", "/bin/false"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    report = json.load(open(os.path.join(run, "report.json")))
    robot = report["robots"][0]
    assert report["ground_truth"] == "ends only" and report["swarm_ate_rmse_m"] is None, report
    assert abs(robot["start_to_end_error_m"] - 0.5) < 1e-9, robot
    assert robot["odometry_start_to_end_error_m"] < 1e-9, robot
    assert robot["keyframes_sent"] == robot["keyframes_received"] == 11, robot
    assert "start-to-end error" in open(os.path.join(run, "report.md")).read()
print("bench_report ends only: ok")
