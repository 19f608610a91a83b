#!/usr/bin/env python3
"""deploy/tools/bench_report.py: the ablation table and its UWB comparison, on reports written here.

Usage: bench_report_test.py REPO_ROOT
"""
import atexit
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile

ROOT = sys.argv[1]
TOOL = os.path.join(ROOT, "deploy", "tools", "bench_report.py")
spec = importlib.util.spec_from_file_location("bench_report", TOOL)
bench_report = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench_report)


def mission(aligned, robots, swarm, world, per_robot, odometry, loops=0, ranges=0):
    return {"swarm_ate_rmse_m": swarm, "world_ate_rmse_m": world, "per_robot_ate_rmse_m": per_robot,
            "odometry_pooled_ate_rmse_m": odometry, "robots_aligned": aligned,
            "robots": [{"robot": r} for r in range(robots)], "loops_accepted": loops, "ranges_accepted": ranges}


def ablation(rows):
    root = tempfile.mkdtemp(prefix="bench_report_test_")
    atexit.register(shutil.rmtree, root, True)
    for name, report in zip(("front_end", "loops", "full"), rows):
        os.makedirs(os.path.join(root, name))
        json.dump(report, open(os.path.join(root, name, "report.json"), "w"))
    r = subprocess.run([sys.executable, TOOL, "--ablation", root], capture_output=True, text=True)
    return r, root


def check(condition, what):
    if not condition:
        print(f"FAIL: {what}", file=sys.stderr)
        sys.exit(1)


# Pooling each robot's own alignment: the RMSE over all poses, not the mean of the RMSEs.
joint = {"robots": {"robot_0": {"own_alignment": {"sse": 4.0, "count": 1}},
                    "robot_1": {"own_alignment": {"sse": 0.0, "count": 3}}}}
check(abs(bench_report.pooled_own_alignment(joint) - 1.0) < 1e-12, "pooled RMSE of sse 4 over 4 poses is 1")
check(bench_report.pooled_own_alignment({"robots": {}}) is None, "no robots: no pooled figure")

# Without UWB only some robots join (uav10_rings): the swarm column names the joined ones, the
# per-robot column compares the rows, and the UWB line says how many joined.
r, root = ablation([mission(1, 10, None, 0.017, 0.025, 0.028),
                    mission(3, 10, None, 0.023, 0.023, 0.028, loops=63),
                    mission(10, 10, 0.038, 0.038, 0.017, 0.028, loops=77, ranges=12901)])
check(r.returncode == 0, f"ablation report failed: {r.stderr}")
table = json.load(open(os.path.join(root, "report.json")))
rows = table["ablation"]
check(rows[0]["swarm_ate_rmse_m"] is None and rows[0]["ratio_to_front_end"] is None, "front end has no swarm figure")
check(abs(rows[2]["ratio_to_front_end"] - 0.038 / 0.028) < 1e-12, "the full row's ratio is against the odometry")
check(abs(table["uwb_gain"]["per_robot_ate_rmse_m"] - (1 - 0.017 / 0.023)) < 1e-12, "per-robot gain")
check("swarm_ate_rmse_m" not in table["uwb_gain"], "no swarm gain without a swarm to compare with")
md = open(os.path.join(root, "report.md")).read()
check("| + loop closures | 3 / 10 | - (the 3 joined: 0.023) | - | 0.023 | 63 | 0 |" in md, f"loops row: {md}")
check("| + UWB (full system) | 10 / 10 | 0.038 | 1.36 | 0.017 | 77 | 12901 |" in md, f"full row: {md}")
check("robots in the world frame 10 / 10 with UWB, 3 / 10 without; per-robot ATE 26 % lower." in md, f"UWB line: {md}")

# Both runs form the swarm (ugv3_campus), and UWB makes it worse: said as higher, not as a negative lower.
r, root = ablation([mission(1, 3, None, 0.02, 0.035, 0.035),
                    mission(3, 3, 0.010, 0.010, 0.010, 0.035, loops=190),
                    mission(3, 3, 0.012, 0.012, 0.011, 0.035, loops=185, ranges=1100)])
check(r.returncode == 0, f"ablation report failed: {r.stderr}")
md = open(os.path.join(root, "report.md")).read()
check("UWB against the run without it: swarm ATE 20 % higher; per-robot ATE 10 % higher." in md, f"UWB line: {md}")

# A missing row is an error that names the file, not a traceback.
os.remove(os.path.join(root, "loops", "report.json"))
r = subprocess.run([sys.executable, TOOL, "--ablation", root], capture_output=True, text=True)
check(r.returncode == 1 and "loops/report.json" in r.stderr and "Traceback" not in r.stderr,
      f"missing row: exit {r.returncode}, {r.stderr}")
print("bench_report ablation: ok")
