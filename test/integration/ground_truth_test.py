#!/usr/bin/env python3
"""deploy/tools/ground_truth.py: every layout it documents becomes the same TUM file, and files it
cannot read end with a message naming the file and line."""
import os
import subprocess
import sys
import tempfile

ROOT = sys.argv[1]
TOOL = os.path.join(ROOT, "deploy", "tools", "ground_truth.py")
POSES = [(1700000000.0, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0), (1700000000.1, 1.5, 2.0, 3.0, 0.0, 0.0, 0.1, 0.995)]


def run(gt, out, *robots):
    return subprocess.run([sys.executable, TOOL, "--gt", gt, "--out", out, *robots], capture_output=True, text=True)


def poses(path):
    return [tuple(float(v) for v in line.split()) for line in open(path)]


def close(a, b):  # stamps to 1 us: a double holds seconds since the epoch to 0.24 us
    return len(a) == len(b) and all(abs(p[0] - q[0]) < 1e-6 and all(abs(x - y) < 1e-9 for x, y in zip(p[1:], q[1:]))
                                    for p, q in zip(a, b))


with tempfile.TemporaryDirectory() as tmp:
    gt, out = os.path.join(tmp, "gt"), os.path.join(tmp, "out")
    os.makedirs(gt)
    with open(os.path.join(gt, "robot_0.tum"), "w") as f:  # TUM, with a comment line
        f.write("# stamp x y z qx qy qz qw\n" + "".join(" ".join(repr(v) for v in p) + "\n" for p in POSES))
    with open(os.path.join(gt, "Bob.csv"), "w") as f:  # a header naming the columns, stamps in ns, commas
        f.write("#timestamp_ns,qw,qx,qy,qz,tx,ty,tz\n")
        for p in POSES:
            f.write(f"{int(round(p[0] * 1e9))},{p[7]},{p[4]},{p[5]},{p[6]},{p[1]},{p[2]},{p[3]}\n")
    with open(os.path.join(gt, "carol.txt"), "w") as f:  # names in another case, spaces, seconds
        f.write("time x y z qx qy qz qw\n" + "".join(" ".join(str(v) for v in p) + "\n" for p in POSES))
    r = run(gt, out, "Alpha:0", "Bob:1", "Carol:2")
    assert r.returncode == 0, r.stderr
    for rid in (0, 1, 2):
        got = poses(os.path.join(out, f"robot_{rid}.tum"))
        assert close(got, POSES), (rid, got)

    with open(os.path.join(gt, "dave.txt"), "w") as f:
        f.write("1 2 3 4 5 6\n")  # neither TUM nor a header
    r = run(gt, out, "Dave:3")
    assert r.returncode == 1 and "dave.txt:1" in r.stderr and "expected TUM" in r.stderr, r.stderr
    with open(os.path.join(gt, "eve.txt"), "w") as f:
        f.write("time x y z\n1 2 3 4\n")  # no orientation columns
    r = run(gt, out, "Eve:4")
    assert r.returncode == 1 and "eve.txt" in r.stderr and "no qx column" in r.stderr, r.stderr
    r = run(gt, out, "Frank:5")
    assert r.returncode == 1 and "no ground-truth file for robot Frank" in r.stderr, r.stderr
print("ground_truth: ok")
