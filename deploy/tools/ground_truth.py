#!/usr/bin/env python3
"""Ground truth of a recorded dataset, as TUM files the evaluation reads.

Usage: ground_truth.py --gt DIR --out DIR NAME:ID [NAME:ID ...]

For each robot NAME with id ID, finds its file in --gt (robot_<ID>.tum, or a file whose name without
extension is NAME in any case, e.g. alpha.txt), detects its column layout, and writes
--out/robot_<ID>.tum (stamp x y z qx qy qz qw, seconds). Layouts read:
- TUM: 8 numbers a line, no header (comment lines starting with # are skipped);
- a header line naming the columns (comma or space separated): a time column (timestamp, time,
  stamp, t, %time, field.header.stamp; nanoseconds when named so or above 1e14), x y z (or tx ty tz,
  px py pz, pos_x ..., position_x ...) and qx qy qz qw (or quaternion_x ..., orientation_x ...).
Exits non-zero naming the file and line on anything else.
"""
import argparse
import os
import re
import sys

TIME = ["timestamp", "time", "stamp", "t", "%time", "field.header.stamp", "timestamp_ns", "time_ns", "sec"]
AXES = {
    "x": ["x", "tx", "px", "pos_x", "position_x", "p_x", "field.pose.pose.position.x"],
    "y": ["y", "ty", "py", "pos_y", "position_y", "p_y", "field.pose.pose.position.y"],
    "z": ["z", "tz", "pz", "pos_z", "position_z", "p_z", "field.pose.pose.position.z"],
    "qx": ["qx", "quaternion_x", "orientation_x", "q_x", "rot_x", "field.pose.pose.orientation.x"],
    "qy": ["qy", "quaternion_y", "orientation_y", "q_y", "rot_y", "field.pose.pose.orientation.y"],
    "qz": ["qz", "quaternion_z", "orientation_z", "q_z", "rot_z", "field.pose.pose.orientation.z"],
    "qw": ["qw", "quaternion_w", "orientation_w", "q_w", "rot_w", "field.pose.pose.orientation.w"],
}


def split(line):
    return [t for t in re.split(r"[,\s]+", line.strip()) if t]


def is_number(token):
    try:
        float(token)
        return True
    except ValueError:
        return False


def find_file(gt_dir, name, rid):
    exact = os.path.join(gt_dir, f"robot_{rid}.tum")
    if os.path.isfile(exact):
        return exact
    matches = [f for f in sorted(os.listdir(gt_dir)) if os.path.splitext(f)[0].lower() == name.lower()]
    if len(matches) != 1:
        raise RuntimeError(f"{gt_dir}: {'no' if not matches else 'more than one'} ground-truth file for robot "
                           f"{name} (looked for robot_{rid}.tum or {name}.*)")
    return os.path.join(gt_dir, matches[0])


def columns(header, path):
    names = [h.strip().lower() for h in header]
    def index(candidates, what):
        for c in candidates:
            if c in names:
                return names.index(c)
        raise RuntimeError(f"{path}: header has no {what} column (columns: {', '.join(header)})")
    t = index(TIME, "time")
    nanoseconds = "ns" in names[t] or names[t] == "%time" or names[t] == "field.header.stamp"
    return t, [index(AXES[a], a) for a in ("x", "y", "z", "qx", "qy", "qz", "qw")], nanoseconds


def read(path):
    rows, layout = [], None
    with open(path) as f:
        for number, line in enumerate(f, 1):
            comment = line.lstrip().startswith("#")
            tokens = split(line.lstrip().lstrip("#"))
            if not tokens:
                continue
            if layout is None and comment:
                try:  # a commented header names the columns; any other comment is skipped
                    layout = columns(tokens, path)
                except RuntimeError:
                    pass
                continue
            if comment:
                continue
            if layout is None:
                if all(is_number(t) for t in tokens):
                    if len(tokens) != 8:
                        raise RuntimeError(f"{path}:{number}: {len(tokens)} numbers and no header: expected TUM "
                                           "(stamp x y z qx qy qz qw)")
                    layout = (0, list(range(1, 8)), False)
                else:
                    layout = columns(tokens, path)
                    continue
            t, cols, ns = layout
            if len(tokens) <= max([t] + cols) or not all(is_number(tokens[i]) for i in [t] + cols):
                raise RuntimeError(f"{path}:{number}: cannot read a pose from '{line.strip()}'")
            stamp = float(tokens[t])
            if ns or stamp > 1e14:
                stamp = int(tokens[t].split(".")[0]) * 1e-9
            rows.append((stamp, [float(tokens[i]) for i in cols]))
    if not rows:
        raise RuntimeError(f"{path}: no poses")
    return rows


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--gt", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("robots", nargs="+", help="NAME:ID")
    args = p.parse_args()
    try:
        os.makedirs(args.out, exist_ok=True)
        for robot in args.robots:
            name, rid = robot.rsplit(":", 1)
            source = find_file(args.gt, name, rid)
            rows = read(source)
            with open(os.path.join(args.out, f"robot_{rid}.tum"), "w") as out:
                for stamp, v in rows:
                    out.write(f"{stamp:.9f} " + " ".join(f"{x:.9g}" for x in v) + "\n")
            print(f"ground_truth: robot {name} ({rid}): {len(rows)} poses from {source}", file=sys.stderr)
    except (OSError, RuntimeError, ValueError) as e:
        print(f"ground_truth: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
