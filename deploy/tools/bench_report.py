#!/usr/bin/env python3
"""Report of one deploy/bench.sh or deploy/replay.sh mission (report.json, report.md, SVG plots), or
the side-by-side table of an ablation (--ablation DIR with front_end/, loops/ and full/ inside).
When the ground truth holds only each robot's start and end pose (a recording without a full
reference), the report gives each robot's start-to-end error instead of the ATE."""
import argparse
import bisect
import csv
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile


def evaluate(tool, gt, est, joint, plot=None):
    """colrio_eval on a file or a directory pair; returns its JSON."""
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        out = f.name
    cmd = [tool, "--gt", gt, "--est", est, "--align", "se3", "--match", "time", "--json", out]
    if joint:
        cmd.append("--joint")
    if plot:
        cmd += ["--plot", plot]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"colrio_eval failed on {est}: {r.stderr.strip()}")
    with open(out) as f:
        data = json.load(f)
    os.unlink(out)
    return data


def over_the_link(topic):
    """A robot's topic that goes to or comes from the server: its outputs for its own software (the
    live world pose, ROS 2 topics) and its ROS 2 sensor input stay on the robot, and are no uplink."""
    return not (topic.startswith("colrio/world_pose/") or topic.startswith("rt/"))


def status_samples(nodes_csv, robot):
    """A robot's status samples from the server's nodes.csv, in the order received: (server clock s,
    session id, node uptime s, bytes sent, bytes received, resident memory bytes, keyframes sent),
    the bytes summed over its topics to and from the server (over_the_link). One status message is a run of consecutive rows (the server
    writes them together), one row per topic: a message starts where the node's fields change or a
    topic repeats, so two messages sent within the same millisecond stay two samples."""
    samples, key, topics = [], None, set()
    with open(nodes_csv) as f:
        for row in csv.DictReader(f):
            if int(row["node_id"]) != robot:
                key = None
                continue
            k = (row["session_id"], row["node_uptime_s"], row["cpu_percent"], row["rss_bytes"])
            if k != key or row["topic"] in topics:
                samples.append([float(row["server_uptime_s"]), int(row["session_id"]), float(row["node_uptime_s"]), 0, 0,
                                int(row["rss_bytes"]), 0])
                key, topics = k, set()
            topics.add(row["topic"])
            if over_the_link(row["topic"]):
                samples[-1][3] += int(row["bytes_sent"])
                samples[-1][4] += int(row["bytes_received"])
            if row["topic"] == "colrio/keyframe":
                samples[-1][6] = int(row["samples_sent"])
    return [tuple(x) for x in samples]


def memory_per_keyframe(points):
    """Bytes of resident memory per keyframe: the least-squares slope of [(keyframes, rss)] over the
    second half of the keyframes (the first also fill what does not grow with them: sample pools,
    allocator arenas), as central_server/src/memory_growth.hpp; None without two keyframe counts."""
    if not points:
        return None
    half = 0.5 * points[-1][0]
    pts = [(float(k), float(m)) for k, m in points if k >= half]
    n = len(pts)
    sx, sy = sum(x for x, _ in pts), sum(y for _, y in pts)
    sxx, sxy = sum(x * x for x, _ in pts), sum(x * y for x, y in pts)
    variance = n * sxx - sx * sx
    if n < 2 or not variance > 1e-9 * n * sxx:
        return None
    return (n * sxy - sx * sy) / variance


def interpolate(xs, ys, x):
    """ys at x, linear between the neighbouring points of the ascending xs (x within them)."""
    i = bisect.bisect_left(xs, x)
    if xs[i] == x:
        return ys[i]
    return ys[i - 1] + (ys[i] - ys[i - 1]) * (x - xs[i - 1]) / (xs[i] - xs[i - 1])


def counter_rates(samples, field, interval_s=5.0):
    """Rates (kB/s) of a cumulative byte counter (samples[i][field]) over whole intervals of the
    node's own clock (its uptime, samples[i][2]): the counter interpolated linearly at each interval
    boundary and differenced, so samples sent a millisecond apart or lost on the way neither spike
    nor dip the curve. Each session is a segment of its own (a restarted node counts from 0 again),
    as is the stretch after a counter went down within a session; a segment's first and last
    partial intervals are dropped. Returns [(x, rate)], x the interval's end on the server's clock
    (the uptime plus the segment's median of server time minus uptime), with (None, None) between
    segments, where a plot breaks its line."""
    sessions = {}
    for sample in samples:
        sessions.setdefault(sample[1], {})[sample[2]] = sample  # one sample per uptime
    segments = []
    for by_uptime in sessions.values():
        segments.append([])
        for uptime in sorted(by_uptime):
            if segments[-1] and by_uptime[uptime][field] < segments[-1][-1][field]:
                segments.append([])
            segments[-1].append(by_uptime[uptime])
    out = []
    for seg in segments:
        offset = statistics.median(s[0] - s[2] for s in seg)
        up, count = [s[2] for s in seg], [s[field] for s in seg]
        rates = []
        k = math.ceil(up[0] / interval_s)
        while (k + 1) * interval_s <= up[-1]:
            t0, t1 = k * interval_s, (k + 1) * interval_s
            rates.append((t1 + offset, (interpolate(up, count, t1) - interpolate(up, count, t0)) / 1e3 / interval_s))
            k += 1
        if rates and out:
            out.append((None, None))
        out += rates
    return out


def plot(tool, path, panels):
    """An SVG of line panels through colrio_plot (the project's one plotter, core/eval/svg_plot)."""
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump({"panels": panels}, f)
        spec = f.name
    r = subprocess.run([tool, spec, path], capture_output=True, text=True)
    os.unlink(spec)
    if r.returncode != 0:
        raise RuntimeError(f"colrio_plot failed on {path}: {r.stderr.strip()}")


def series(label, points):
    """A colrio_plot series from [(x, y)] (None for a break)."""
    return {"label": label, "x": [p[0] for p in points], "y": [p[1] for p in points]}


def histogram_steps(values, edges):
    """A step outline [(x, count)] of the values counted in the bins between consecutive edges."""
    counts = [0] * (len(edges) - 1)
    for v in values:
        i = min(len(counts) - 1, max(0, bisect.bisect_right(edges, v) - 1))
        counts[i] += 1
    pts = [(edges[0], 0)]
    for i, c in enumerate(counts):
        pts += [(edges[i], c), (edges[i + 1], c)]
    return pts + [(edges[-1], 0)]


def percentile(sorted_values, q):
    """Nearest-rank percentile of an ascending list; None when empty."""
    if not sorted_values:
        return None
    return sorted_values[min(len(sorted_values) - 1, int(q * len(sorted_values)))]


def fmt(value, digits=3):
    """A figure for a table: '-' when there is none."""
    return f"{value:.{digits}f}" if value is not None else "-"


def pooled_own_alignment(joint):
    """RMSE over every robot's poses with each robot aligned on its own, from a --joint evaluation."""
    own = [e["own_alignment"] for e in joint.get("robots", {}).values()]
    count = sum(e["count"] for e in own)
    return (sum(e["sse"] for e in own) / count) ** 0.5 if count else None


def linked_dir(root, name, files):
    """A directory under root of symlinks {link name: target}: colrio_eval pairs files by name."""
    d = os.path.join(root, name)
    os.makedirs(d)
    for link, target in files.items():
        os.symlink(target, os.path.join(d, link))
    return d


def mission_report(args):
    with tempfile.TemporaryDirectory(prefix="colrio_report_") as tmp:
        return write_mission_report(args, tmp)


def read_tum(path):
    """[(stamp, (x, y, z), (qx, qy, qz, qw))] of a TUM file."""
    poses = []
    with open(path) as f:
        for number, line in enumerate(f, 1):
            v = line.split()
            if not v or v[0].startswith("#"):
                continue
            if len(v) != 8:
                raise ValueError(f"{path}:{number}: expected 8 numbers (TUM)")
            n = [float(x) for x in v]
            poses.append((n[0], tuple(n[1:4]), tuple(n[4:8])))
    return poses


def quat_mul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def rotate(q, v):
    x, y, z, _ = quat_mul(quat_mul(q, (v[0], v[1], v[2], 0.0)), (-q[0], -q[1], -q[2], q[3]))
    return (x, y, z)


def start_to_end(a, b):
    """The end pose b in the frame of the start pose a: (translation, rotation quaternion)."""
    inv = (-a[2][0], -a[2][1], -a[2][2], a[2][3])
    return rotate(inv, tuple(b[1][i] - a[1][i] for i in range(3))), quat_mul(inv, b[2])


def nearest(poses, stamp, what):
    best = min(poses, key=lambda p: abs(p[0] - stamp))
    if abs(best[0] - stamp) > 1.0:
        raise RuntimeError(f"{what}: no pose within 1 s of the ground truth's stamp {stamp:.3f}")
    return best


def truth_position(truth, stamps, stamp):
    """The truth's position at stamp, linear between its two nearest poses; None outside it or
    across a gap of more than 1 s."""
    i = bisect.bisect_left(stamps, stamp)
    if i < len(stamps) and stamps[i] == stamp:
        return truth[i][1]
    if i == 0 or i == len(stamps) or stamps[i] - stamps[i - 1] > 1.0:
        return None
    a, b = truth[i - 1], truth[i]
    w = (stamp - a[0]) / (b[0] - a[0])
    return tuple(a[1][k] + w * (b[1][k] - a[1][k]) for k in range(3))


def poses_in_final_world(live, entries, times_left):
    """The live poses of the robot's last stay in a world frame. `entries`: the stamp of the first
    pose of each stay (done.json's world_entries); `times_left`: how often the server's world moved
    to other robots and took this one out (corrections.csv, left_world). The poses before the last
    entry were in a frame the final alignment does not describe; and when the robot left its last
    recorded stay, it rejoined (if at all) after its last pose, so none is in the final world."""
    if not entries:
        return live
    if times_left >= len(entries):
        return []
    return [p for p in live if p[0] >= entries[-1]]


def online_world_errors(truth, live, alignment):
    """[(stamp, position error m)] of a robot's live world poses (world.tum: what it published at
    each LiDAR frame once aligned) against the truth, after the swarm's one SE(3) alignment of the
    world frame to the truth (colrio_eval --joint's joint_alignment: truth = scale R p + t); poses
    where the truth has no position (outside it, or across a gap) are left out."""
    R, t, scale = alignment["rotation"], alignment["translation"], alignment["scale"]
    stamps = [p[0] for p in truth]
    errors = []
    for stamp, p, _ in live:
        g = truth_position(truth, stamps, stamp)
        if g is None:
            continue
        q = [scale * sum(R[r][c] * p[c] for c in range(3)) + t[r] for r in range(3)]
        errors.append((stamp, sum((q[k] - g[k]) ** 2 for k in range(3)) ** 0.5))
    return errors


def truth_pose(truth, stamps, stamp):
    """The truth's pose at stamp: position linear and orientation normalised-linear between its two
    nearest poses (short steps); None outside it or across a gap of more than 1 s."""
    g = truth_position(truth, stamps, stamp)
    if g is None:
        return None
    i = bisect.bisect_left(stamps, stamp)
    if i < len(stamps) and stamps[i] == stamp:
        return g, truth[i][2]
    a, b = truth[i - 1], truth[i]
    w = (stamp - a[0]) / (b[0] - a[0])
    qb = b[2] if sum(x * y for x, y in zip(a[2], b[2])) >= 0 else tuple(-x for x in b[2])
    q = tuple(a[2][k] + w * (qb[k] - a[2][k]) for k in range(4))
    n = sum(x * x for x in q) ** 0.5
    return g, tuple(x / n for x in q)


def gauge_alignment(truth, first):
    """The world frame in the truth's, fixed where the back end holds the world: at the root robot's
    first keyframe `first` (its final estimate, (stamp, position, quaternion)), truth = q p + t with
    q the truth's orientation there times the estimate's inverse; None where the truth has no pose."""
    at = truth_pose(truth, [p[0] for p in truth], first[0])
    if at is None:
        return None
    inverse = (-first[2][0], -first[2][1], -first[2][2], first[2][3])
    q = quat_mul(at[1], inverse)
    turned = rotate(q, first[1])
    return q, tuple(at[0][k] - turned[k] for k in range(3))


def read_position_covariances(path):
    """{stamp: 3x3 position covariance (rows)} of a robot's world_covariance.csv."""
    out = {}
    with open(path) as f:
        for row in csv.DictReader(f):
            xx, xy, xz, yy, yz, zz = (float(row[k]) for k in ("xx", "xy", "xz", "yy", "yz", "zz"))
            out[float(row["t"])] = [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]
    return out


def solve3(C, e):
    """C^-1 e for a symmetric positive definite 3x3 C (Cramer's rule); None when singular."""
    (a, b, c), (_, d, f), (_, _, g) = C
    det = a * (d * g - f * f) - b * (b * g - c * f) + c * (b * f - c * d)
    if not det > 0.0:
        return None
    inv = [[d * g - f * f, c * f - b * g, b * f - c * d],
           [c * f - b * g, a * g - c * c, b * c - a * f],
           [b * f - c * d, b * c - a * f, a * d - b * b]]
    return [sum(inv[r][k] * e[k] for k in range(3)) / det for r in range(3)]


def world_nees(truth, live, covariances, gauge):
    """Mean over the live world poses that have a covariance (world_covariance.csv) of the
    normalised position error e' C^-1 e / 3, e the pose's error against the truth in the world
    frame fixed at its gauge (gauge_alignment: the covariance is relative to that point) and C its
    covariance turned into the truth's frame: 1 when the covariance states the error, below when it
    overstates it. None without such poses."""
    q, t = gauge
    stamps = [p[0] for p in truth]
    values = []
    for stamp, p, _ in live:
        C = covariances.get(stamp)
        g = truth_position(truth, stamps, stamp) if C is not None else None
        if g is None:
            continue
        turned = rotate(q, p)
        e = [turned[k] + t[k] - g[k] for k in range(3)]
        R = [rotate(q, tuple(1.0 if k == c else 0.0 for k in range(3))) for c in range(3)]  # columns
        Ct = [[sum(R[i][r] * C[i][j] * R[j][c] for i in range(3) for j in range(3)) for c in range(3)] for r in range(3)]
        x = solve3(Ct, e)
        if x is not None:
            values.append(sum(e[k] * x[k] for k in range(3)) / 3.0)
    return sum(values) / len(values) if values else None


def rmse_of(errors):
    """RMSE of [(stamp, error)]; None when empty."""
    return (sum(e * e for _, e in errors) / len(errors)) ** 0.5 if errors else None


def correction_figures(corrections, latency):
    """From a robot's corrections.csv and correction_latency.csv: the latencies (ms) of its
    keyframes, each from its write to the first correction including it, ascending; the corrections
    it applied; and how many it refused or ignored, by reason."""
    applied, others = 0, {}
    with open(corrections) as f:
        for row in csv.DictReader(f):
            if row["result"] == "applied":
                applied += 1
            else:
                others[row["result"]] = others.get(row["result"], 0) + 1
    with open(latency) as f:
        latencies = sorted(float(row["latency_ms"]) for row in csv.DictReader(f))
    return latencies, applied, others


def start_to_end_error(truth, estimate, what):
    """Translation error (m) of the estimate's start-to-end motion against the truth's, each in its
    own start frame (so no alignment is needed): the figure when the ground truth holds only the
    ends, as for recordings that surveyed where each robot started and stopped."""
    t_gt, q_gt = start_to_end(truth[0], truth[-1])
    t_est, q_est = start_to_end(nearest(estimate, truth[0][0], what), nearest(estimate, truth[-1][0], what))
    # error = gt^-1 * est: its translation is R_gt^T (t_est - t_gt)
    inv = (-q_gt[0], -q_gt[1], -q_gt[2], q_gt[3])
    e = rotate(inv, tuple(t_est[i] - t_gt[i] for i in range(3)))
    return sum(x * x for x in e) ** 0.5


def write_ends_report(args, run, truth_files, summary):
    robots = []
    for r in range(args.robots):
        truth = read_tum(truth_files[f"robot_{r}.tum"])
        done = json.load(open(os.path.join(run, f"robot{r}", "done.json")))
        server_robot = summary["robots"].get(str(r), {})
        robots.append({
            "robot": r,
            "start_to_end_error_m": start_to_end_error(truth, read_tum(os.path.join(run, "server", f"robot_{r}.tum")),
                                                       f"robot {r} (server)"),
            "odometry_start_to_end_error_m": start_to_end_error(
                truth, read_tum(os.path.join(run, f"robot{r}", "odometry.tum")), f"robot {r} (odometry)"),
            "aligned": server_robot.get("aligned", False),
            "keyframes_sent": done["keyframes_sent"],
            "keyframes_received": server_robot.get("keyframes", 0),
        })
    report = {"scenario": args.name or os.path.basename(os.path.abspath(args.dataset).rstrip("/")),
              "ground_truth": "ends only", "loops_enabled": bool(args.loops), "uwb_enabled": bool(args.uwb),
              "swarm_ate_rmse_m": None, "robots_aligned": sum(1 for x in robots if x["aligned"]), "robots": robots}
    json.dump(report, open(os.path.join(run, "report.json"), "w"), indent=2)
    md = [f"# {report['scenario']}: loops {'on' if args.loops else 'off'}, UWB {'on' if args.uwb else 'off'}", "",
          "The ground truth holds only each robot's start and end: start-to-end error (the end pose in the start "
          "pose's frame, estimate against truth), no ATE.", "",
          f"{report['robots_aligned']}/{args.robots} robots in the world frame", "",
          "| robot | start-to-end error m | odometry start-to-end error m | keyframes sent / received |", "|---|---|---|---|"]
    for x in robots:
        md.append(f"| {x['robot']} | {x['start_to_end_error_m']:.3f} | {x['odometry_start_to_end_error_m']:.3f} | "
                  f"{x['keyframes_sent']} / {x['keyframes_received']} |")
    open(os.path.join(run, "report.md"), "w").write("\n".join(md) + "\n")
    print("\n".join(md))


def write_mission_report(args, tmp):
    run, ds = os.path.abspath(args.run), os.path.abspath(args.dataset)  # symlink targets
    summary = json.load(open(os.path.join(run, "server", "summary.json")))
    robot_ids = range(args.robots)
    truth_dir = os.path.abspath(args.truth) if args.truth else os.path.join(ds, "ground_truth")
    truth = lambda ids: {f"robot_{r}.tum": os.path.join(truth_dir, f"robot_{r}.tum") for r in ids}
    if any(len(read_tum(f)) < 3 for f in truth(robot_ids).values()):
        return write_ends_report(args, run, truth(robot_ids), summary)
    estimate = lambda ids: {f"robot_{r}.tum": os.path.join(run, "server", f"robot_{r}.tum") for r in ids}
    gt = linked_dir(tmp, "gt", truth(robot_ids))
    swarm = evaluate(args.eval, gt, linked_dir(tmp, "est", estimate(robot_ids)), True,
                     os.path.join(run, "trajectories.svg"))
    # The robots in the world frame, with one alignment: how well the ones that joined agree
    # (the swarm figure when every robot joined; without UWB on uav10_rings only one group joins).
    in_world = [r for r in robot_ids if summary["robots"].get(str(r), {}).get("aligned", False)]
    world = swarm if len(in_world) == args.robots else None
    if in_world and world is None:
        world = evaluate(args.eval, linked_dir(tmp, "world_gt", truth(in_world)),
                         linked_dir(tmp, "world_est", estimate(in_world)), True)
    # Each robot's server trajectory aligned to its own truth, pooled: its shape, comparable
    # between runs whether or not the robots share a frame, and with the front end's figure below.
    per_robot_pooled = pooled_own_alignment(swarm)
    # The front end alone: each robot's own odometry, aligned to its own truth (favours it: no
    # robot has to agree with another), pooled over all robots' sweeps.
    odometry = {f"robot_{r}.tum": os.path.join(run, f"robot{r}", "odometry.tum") for r in robot_ids}
    odometry_pooled = evaluate(args.eval, gt, linked_dir(tmp, "odometry", odometry), False)

    # Keyframe transit per robot: the pose part taken by the server minus the writer's source
    # timestamp (one host's clock), by keyframe stamp; and the clouds' (from their write, after
    # any wait in the robot's queue: robot_node/src/uplink_control.hpp).
    transit, stamped = {}, []
    with open(os.path.join(run, "server", "keyframes.csv")) as f:
        for row in csv.DictReader(f):
            transit.setdefault(int(row["robot_id"]), []).append(float(row["transit_ms"]))
            stamped.append((float(row["stamp"]), float(row["transit_ms"])))
    pooled_transit = sorted(t for ts in transit.values() for t in ts)
    cloud_transit = {}
    clouds_csv = os.path.join(run, "server", "clouds.csv")
    if os.path.exists(clouds_csv):
        with open(clouds_csv) as f:
            for row in csv.DictReader(f):
                cloud_transit.setdefault(int(row["robot_id"]), []).append(float(row["transit_ms"]))
    pooled_cloud_transit = sorted(t for ts in cloud_transit.values() for t in ts)
    # Whether the poses fall behind as the mission goes on: the p95 over the first and the last
    # 60 s of keyframe stamps (or thirds of the mission, when it is shorter than 180 s).
    trend = {}
    if stamped:
        t0, t1 = min(t for t, _ in stamped), max(t for t, _ in stamped)
        span = min(60.0, (t1 - t0) / 3.0)
        trend = {"window_s": span,
                 "first_p95_ms": percentile(sorted(x for t, x in stamped if t <= t0 + span), 0.95),
                 "last_p95_ms": percentile(sorted(x for t, x in stamped if t >= t1 - span), 0.95)}

    # The world's gauge in the truth's frame, for the live covariances (relative to it): the root
    # robot's first keyframe, unless the world moved to other robots since.
    gauge = None
    root_file = os.path.join(run, "server", "world_root.json")
    if os.path.exists(root_file) and summary.get("backend", {}).get("world_moves", 0) == 0:
        root = json.load(open(root_file))["robot"]
        root_estimate = read_tum(os.path.join(run, "server", f"robot_{root}.tum"))
        if root_estimate:
            gauge = gauge_alignment(read_tum(truth(robot_ids)[f"robot_{root}.tum"]), root_estimate[0])

    robots = []
    uplink, downlink, world_error = [], [], []
    for r in range(args.robots):
        done = json.load(open(os.path.join(run, f"robot{r}", "done.json")))
        # Written at shutdown: payload per topic, and with --link what went on the wire.
        traffic_file = os.path.join(run, f"robot{r}", "traffic.json")
        traffic = json.load(open(traffic_file)) if os.path.exists(traffic_file) else {"traffic": [], "link": None}
        payload_sent = sum(t["bytes_sent"] for t in traffic["traffic"] if over_the_link(t["topic"]))
        link = traffic["link"]
        ts = sorted(transit.get(r, []))
        cts = sorted(cloud_transit.get(r, []))
        odo = odometry_pooled["robots"][f"robot_{r}"]
        with open(os.path.join(run, f"robot{r}", "odometry.csv")) as f:
            rows = list(csv.DictReader(f))
        frame_ms = [float(x["process_ms"]) for x in rows]
        frame_cpu_ms = [float(x["cpu_ms"]) for x in rows if x.get("cpu_ms") not in (None, "")]
        data_s = float(rows[-1]["t"]) - float(rows[0]["t"]) if rows else 0.0
        samples = status_samples(os.path.join(run, "server", "nodes.csv"), r)
        # Per second of data: what the link must carry when the mission runs in real time (a run
        # faster than real time squeezes the same bytes into less wall time).
        # The totals come from the robot's own counters at shutdown (traffic.json), so a robot
        # whose status messages never reached the server (best effort) still gets its rates.
        payload_received = sum(t["bytes_received"] for t in traffic["traffic"] if over_the_link(t["topic"]))
        up, down = payload_sent / 1e3 / max(data_s, 1e-9), payload_received / 1e3 / max(data_s, 1e-9)
        up_wall = down_wall = None
        # The newest session's samples: its totals over its uptime, its memory.
        newest = sorted((x for x in samples if x[1] == samples[-1][1]), key=lambda x: x[2]) if samples else []
        if newest:
            last = newest[-1]
            up_wall, down_wall = last[3] / 1e3 / max(last[2], 1e-9), last[4] / 1e3 / max(last[2], 1e-9)
        uplink.append(series(f"robot {r}", counter_rates(samples, 3)))
        downlink.append(series(f"robot {r}", counter_rates(samples, 4)))
        joint_entry = swarm.get("robots", {}).get(f"robot_{r}", {})
        server_robot = summary["robots"].get(str(r), {})
        world_file = os.path.join(run, f"robot{r}", "world.tum")  # absent from runs before the live world pose
        live = read_tum(world_file) if os.path.exists(world_file) else []
        entries = done.get("world_entries", [])
        corrections_file = os.path.join(run, f"robot{r}", "corrections.csv")
        times_left = 0
        if os.path.exists(corrections_file):
            with open(corrections_file) as f:
                times_left = sum(1 for row in csv.DictReader(f) if row.get("result") == "left_world")
        final_world = poses_in_final_world(live, entries, times_left)
        errors = (online_world_errors(read_tum(truth(robot_ids)[f"robot_{r}.tum"]), final_world,
                                      swarm["joint_alignment"])
                  if final_world and "joint_alignment" in swarm else [])
        online_rmse, online_n = rmse_of(errors), len(errors)
        covariance_file = os.path.join(run, f"robot{r}", "world_covariance.csv")
        nees = (world_nees(read_tum(truth(robot_ids)[f"robot_{r}.tum"]), final_world,
                           read_position_covariances(covariance_file), gauge)
                if gauge and final_world and os.path.exists(covariance_file) else None)
        data_start = float(rows[0]["t"]) if rows else 0.0
        world_error.append(series(f"robot {r}", [(t - data_start, e) for t, e in errors]))
        latencies, applied, ignored = (correction_figures(os.path.join(run, f"robot{r}", "corrections.csv"),
                                                          os.path.join(run, f"robot{r}", "correction_latency.csv"))
                                       if os.path.exists(world_file) else ([], 0, {}))
        robots.append({
            "robot": r,
            "ate_rmse_m": joint_entry.get("rmse"),
            "own_alignment_ate_rmse_m": joint_entry.get("own_alignment", {}).get("rmse"),
            "odometry_ate_rmse_m": odo["rmse"],
            # The live world poses as the robot published them, since it last entered the final world.
            "online_world_ate_m": online_rmse,
            "online_world_poses": online_n,
            # Their position error against the covariance the robot published with them (1: right).
            "online_world_nees": nees,
            "time_to_align_s": live[0][0] - float(rows[0]["t"]) if live and rows else None,
            "world_entries": len(entries),
            "correction_latency_ms_median": percentile(latencies, 0.5),
            "correction_latency_ms_p95": percentile(latencies, 0.95),
            "corrections_applied": applied,
            "corrections_not_applied": ignored,
            "world_pose_jumps": done.get("world_pose_jumps"),
            "world_pose_jump_max_m": done.get("world_pose_max_jump_m"),
            "odometry_drift_percent": odo.get("drift", {}).get("translation_percent"),
            "aligned": server_robot.get("aligned", False),
            "frame_ms_median": statistics.median(frame_ms) if frame_ms else None,
            "frame_ms_p95": percentile(sorted(frame_ms), 0.95),
            "frame_cpu_ms_median": statistics.median(frame_cpu_ms) if frame_cpu_ms else None,
            "uplink_kBps": up,
            "downlink_kBps": down,
            # The robot process's resident memory (its newest session), last reported and per keyframe sent.
            "rss_mb": newest[-1][5] / 1e6 if newest else None,
            "rss_bytes_per_keyframe": memory_per_keyframe([(x[6], x[5]) for x in newest]),
            "uplink_kBps_wall": up_wall,
            "downlink_kBps_wall": down_wall,
            "keyframes_sent": done["keyframes_sent"],
            "keyframes_received": server_robot.get("keyframes", 0),
            "ranges_sent": done["ranges_sent"],
            "registrations_failed": done["registrations_failed"],
            # The server's estimates given back to the odometry (robot_node --feedback).
            "feedback": done.get("feedback"),
            "feedback_applied": done.get("feedback_applied"),
            "feedback_priors": done.get("feedback_priors"),
            "feedback_refused": done.get("feedback_refused"),
            "feedback_max_shift_m": done.get("feedback_max_shift_m"),
            "data_s": data_s,
            "keyframe_transit_ms_median": percentile(ts, 0.5),
            "keyframe_transit_ms_p95": percentile(ts, 0.95),
            "keyframe_transit_ms_max": ts[-1] if ts else None,
            # Clouds: sent, dropped by the robot (too old for its link), coarsened to fit it, received.
            "clouds_sent": done.get("clouds_sent"),
            "clouds_dropped": done.get("clouds_dropped"),
            "clouds_coarsened": done.get("clouds_coarsened"),
            "clouds_received": summary.get("cloud_arrivals", {}).get(str(r), {}).get("clouds"),
            "cloud_transit_ms_median": percentile(cts, 0.5),
            "cloud_transit_ms_p95": percentile(cts, 0.95),
            "payload_bytes_sent": payload_sent,
            "wire_bytes_sent": link["bytes_sent"] if link else None,
            # Over the process's life: the link carries repairs and heartbeats after the data ends.
            "wire_kBps": link["bytes_sent"] / 1e3 / traffic["uptime_s"] if link and traffic.get("uptime_s") else None,
            # The process's CPU time over its life, odometry and DDS (encryption too) together.
            "cpu_s": traffic.get("cpu_s"),
            "cpu_ms_per_keyframe": 1e3 * traffic["cpu_s"] / done["keyframes_sent"]
                                   if traffic.get("cpu_s") is not None and done["keyframes_sent"] else None,
            "link": link,
        })
    plot_tool = args.plot or os.path.join(os.path.dirname(args.eval), "colrio_plot")
    clock = "server clock (s)"
    plot(plot_tool, os.path.join(run, "uplink.svg"),
         [{"title": "uplink per robot (payload sent, 5 s intervals)", "x_label": clock, "y_label": "kB/s",
           "y_from_zero": True, "series": uplink}])
    plot(plot_tool, os.path.join(run, "downlink.svg"),
         [{"title": "downlink per robot (payload received, 5 s intervals)", "x_label": clock, "y_label": "kB/s",
           "y_from_zero": True, "series": downlink}])
    plot(plot_tool, os.path.join(run, "world_error.svg"),
         [{"title": "live world-frame error (as published, after the swarm's one alignment)",
           "x_label": "time since the robot's first frame (s)", "y_label": "position error (m)",
           "y_from_zero": True, "series": world_error}])
    if pooled_transit:
        top = pooled_transit[-1] if pooled_transit[-1] > 0 else 1.0
        edges = [top * i / 40 for i in range(41)]
        plot(plot_tool, os.path.join(run, "transit.svg"),
             [{"title": "keyframe transit (taken by the server minus source stamp)", "x_label": "transit (ms)",
               "y_label": "keyframes per bin", "y_from_zero": True,
               "series": [series(f"robot {r}", histogram_steps(transit[r], edges)) for r in sorted(transit)]}])
    loops = summary.get("backend", {}).get("loops", {})
    ranges = summary.get("backend", {}).get("ranges", {})
    wall = max((float(json.load(open(os.path.join(run, f"robot{r}", "done.json"))).get("wall_s", 0)) for r in range(args.robots)), default=0)
    data = max((x["data_s"] for x in robots), default=0.0)
    report = {
        "scenario": args.name or os.path.basename(ds.rstrip("/")),
        "loops_enabled": bool(args.loops),
        "uwb_enabled": bool(args.uwb),
        # One SE(3) alignment for all robots; meaningless (null) unless every robot is in the world frame.
        "swarm_ate_rmse_m": swarm["rmse"] if all(x["aligned"] for x in robots) else None,
        "world_ate_rmse_m": world["rmse"] if world else None,
        "per_robot_ate_rmse_m": per_robot_pooled,
        "odometry_pooled_ate_rmse_m": odometry_pooled["rmse"],
        "robots_aligned": sum(1 for x in robots if x["aligned"]),
        "robots": robots,
        "loops_accepted": loops.get("intra_accepted", 0) + loops.get("inter_accepted", 0) - loops.get("gnc_outliers", 0),
        "loops_rejected": loops.get("intra_rejected", 0) + loops.get("inter_rejected", 0) + loops.get("gnc_outliers", 0),
        "loops": loops,
        "ranges_accepted": ranges.get("added", 0) - ranges.get("gnc_outliers", 0),
        "ranges_rejected": sum(ranges.get(k, 0) for k in ("likely_nlos", "inconsistent", "too_short", "gated", "unplaceable",
                                                          "gnc_outliers")),
        "ranges": ranges,
        "real_time_factor": data / wall if wall > 0 else None,
        "keyframe_transit_ms_median": percentile(pooled_transit, 0.5),
        "keyframe_transit_ms_p95": percentile(pooled_transit, 0.95),
        "keyframe_transit_ms_max": pooled_transit[-1] if pooled_transit else None,
        "keyframe_transit_trend": trend,
        "cloud_transit_ms_median": percentile(pooled_cloud_transit, 0.5),
        "cloud_transit_ms_p95": percentile(pooled_cloud_transit, 0.95),
        "clouds_dropped": sum(x["clouds_dropped"] or 0 for x in robots),
        "clouds_coarsened": sum(x["clouds_coarsened"] or 0 for x in robots),
        "server_link": summary.get("link"),
        "server_rss_mb": summary.get("rss_mb"),
        "server_rss_bytes_per_keyframe": summary.get("rss_bytes_per_keyframe"),
        "server_uptime_s": summary.get("uptime_s"),
        "server_cpu_s": summary.get("cpu_s"),
        "server_cpu_ms_per_keyframe": 1e3 * summary["cpu_s"] / summary["keyframes"]
                                      if summary.get("cpu_s") is not None and summary.get("keyframes") else None,
    }
    # Bytes on the wire (payload, retransmissions, heartbeats, acknowledgements, discovery) over
    # the payload the robots wrote: what reliability and the protocol cost on this link.
    if all(x["wire_bytes_sent"] is not None for x in robots) and robots:
        report["robot_wire_overhead"] = (sum(x["wire_bytes_sent"] for x in robots) /
                                         max(1, sum(x["payload_bytes_sent"] for x in robots)))
    json.dump(report, open(os.path.join(run, "report.json"), "w"), indent=2)
    if report["swarm_ate_rmse_m"] is not None:
        swarm_text = f"**{report['swarm_ate_rmse_m']:.3f} m**"
    elif report["world_ate_rmse_m"] is not None:
        swarm_text = (f"none (not every robot is in the world frame; the {report['robots_aligned']} that are: "
                      f"{report['world_ate_rmse_m']:.3f} m)")
    else:
        swarm_text = "none (no robot is in the world frame)"
    md = [f"# {report['scenario']}: loops {'on' if args.loops else 'off'}, UWB {'on' if args.uwb else 'off'}", "",
          f"swarm ATE (one SE(3) alignment for all robots): {swarm_text}; "
          f"{report['robots_aligned']}/{args.robots} robots in the world frame; real-time factor "
          f"{report['real_time_factor'] or 0:.2f}", "",
          f"each robot's estimate aligned to its own truth, pooled: {fmt(per_robot_pooled)} m; "
          f"the front end alone (each robot's odometry so aligned): {report['odometry_pooled_ate_rmse_m']:.3f} m", "",
          f"loops accepted {report['loops_accepted']}, rejected {report['loops_rejected']}; "
          f"ranges accepted {report['ranges_accepted']}, rejected {report['ranges_rejected']}", "",
          "odometry ATE: the robot's odometry.tum, with the server's estimates fed back into it with "
          "robot_node --feedback (feedback column: corrections taken (of which also smoother priors) / refused, largest "
          "shift)", "",
          "| robot | ATE (joint) m | ATE (own alignment) m | odometry ATE m | feedback | frame ms (median, wall) | frame CPU ms (median) | uplink kB/s of data | downlink kB/s of data | keyframes sent / received |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for x in robots:
        feedback = (f"{x['feedback_applied']} ({x['feedback_priors']}) / {x['feedback_refused']} "
                    f"({fmt(x['feedback_max_shift_m'], 3)} m)"
                    if x["feedback"] else "off")
        md.append(f"| {x['robot']} | {fmt(x['ate_rmse_m'])} | {fmt(x['own_alignment_ate_rmse_m'])} | "
                  f"{x['odometry_ate_rmse_m']:.3f} | {feedback} | {x['frame_ms_median']:.1f} | {fmt(x['frame_cpu_ms_median'], 1)} | "
                  f"{x['uplink_kBps']:.1f} | {x['downlink_kBps']:.2f} | {x['keyframes_sent']} / {x['keyframes_received']} |")
    md += ["", "The robots' live world poses, as each published them at every LiDAR frame once in the final world "
               "frame, after the swarm's one alignment to the truth (the swarm ATE's); entries > 1: the server's world "
               "moved to other robots and this one joined it again; NEES: their position error against the "
               "covariance published with them, per axis, from the world's fixed point (1: the covariance is right, "
               "below: it overstates the error):", "",
           "| robot | online world ATE m | NEES | time to align s | world entries | correction latency ms (median / p95) | corrections applied | jumps (max m) |",
           "|---|---|---|---|---|---|---|---|"]
    for x in robots:
        md.append(f"| {x['robot']} | {fmt(x['online_world_ate_m'])} | {fmt(x['online_world_nees'], 2)} | "
                  f"{fmt(x['time_to_align_s'], 1)} | {x['world_entries']} | "
                  f"{fmt(x['correction_latency_ms_median'], 0)} / {fmt(x['correction_latency_ms_p95'], 0)} | "
                  f"{x['corrections_applied']} | {x['world_pose_jumps']} ({fmt(x['world_pose_jump_max_m'], 2)}) |")
    if report["keyframe_transit_ms_median"] is not None:
        md += ["", f"keyframe pose transit (taken by the server minus source timestamp): median "
                   f"{report['keyframe_transit_ms_median']:.1f} ms, p95 {report['keyframe_transit_ms_p95']:.1f} ms, "
                   f"max {report['keyframe_transit_ms_max']:.1f} ms; p95 over the first / last "
                   f"{trend['window_s']:.0f} s of stamps {fmt(trend['first_p95_ms'], 0)} / {fmt(trend['last_p95_ms'], 0)} ms"]
    if report["cloud_transit_ms_median"] is not None:
        md += ["", f"clouds: transit from their write median {report['cloud_transit_ms_median']:.1f} ms, p95 "
                   f"{report['cloud_transit_ms_p95']:.1f} ms; per robot sent / dropped (too old for the link) / "
                   f"coarsened / received: " +
               ", ".join(f"{x['robot']}: {x['clouds_sent']} / {x['clouds_dropped']} / {x['clouds_coarsened']} / "
                         f"{x['clouds_received']}" for x in robots)]
    if report["server_rss_mb"] is not None:
        per_robot = [x["rss_bytes_per_keyframe"] for x in robots if x["rss_bytes_per_keyframe"] is not None]
        md += ["", f"resident memory (the slope over the second half of the keyframes): server "
                   f"{report['server_rss_mb']:.0f} MB, {fmt((report['server_rss_bytes_per_keyframe'] or 0) / 1e3, 1)} kB "
                   f"per keyframe; robots {min(x['rss_mb'] or 0 for x in robots):.0f} to "
                   f"{max(x['rss_mb'] or 0 for x in robots):.0f} MB" +
                   (f", {min(per_robot) / 1e3:.0f} to {max(per_robot) / 1e3:.0f} kB per keyframe sent" if per_robot else "")]
    if report["server_cpu_ms_per_keyframe"] is not None:
        per_robot = [x["cpu_ms_per_keyframe"] for x in robots if x["cpu_ms_per_keyframe"] is not None]
        md += ["", f"CPU time per keyframe: server {report['server_cpu_ms_per_keyframe']:.0f} ms" +
                   (f", robots {min(per_robot):.0f} to {max(per_robot):.0f} ms" if per_robot else "")]
    if "robot_wire_overhead" in report:
        md += ["", f"robots' bytes on the wire / payload written: {report['robot_wire_overhead']:.2f}"]
    md += ["", "Plots: trajectories.svg, uplink.svg, downlink.svg, world_error.svg" +
           (", transit.svg" if pooled_transit else "")]
    open(os.path.join(run, "report.md"), "w").write("\n".join(md) + "\n")
    print("\n".join(md))


def ablation_report(root):
    rows = []
    for name, label in (("front_end", "front end only"), ("loops", "+ loop closures"), ("full", "+ UWB (full system)")):
        rows.append((label, json.load(open(os.path.join(root, name, "report.json")))))
    # The front end alone cannot put robots into one frame, so its figure is each robot's odometry
    # aligned to its own truth (pooled over every frame): a lower bound for what it could be, not a
    # swarm figure. The swarm figures are set against it. The per-robot column holds the server's
    # keyframe trajectories, each aligned to its own truth, and compares like with like in every row.
    base = rows[0][1]["odometry_pooled_ate_rmse_m"]
    md = ["| configuration | robots in the world frame | swarm ATE m (one alignment) | ratio to front end | "
          "per-robot ATE m (each its own alignment) | loops | ranges |", "|---|---|---|---|---|---|---|"]
    table = []
    for label, r in rows:
        swarm, world = r["swarm_ate_rmse_m"], r.get("world_ate_rmse_m")
        per_robot = r.get("per_robot_ate_rmse_m")
        n = len(r["robots"])
        swarm_text = fmt(swarm) if swarm is not None or world is None else f"- (the {r['robots_aligned']} joined: {world:.3f})"
        ratio = fmt(swarm / base if swarm is not None else None, 2)
        md.append(f"| {label} | {r['robots_aligned']} / {n} | {swarm_text} | {ratio} | {fmt(per_robot)} | "
                  f"{r['loops_accepted']} | {r['ranges_accepted']} |")
        table.append({"configuration": label, "robots_aligned": r["robots_aligned"], "robots": n,
                      "swarm_ate_rmse_m": swarm, "world_ate_rmse_m": world,
                      "ratio_to_front_end": swarm / base if swarm is not None else None,
                      "per_robot_ate_rmse_m": per_robot})
    # UWB against the run without it: the full row against the loops row.
    without, with_uwb = table[1], table[2]
    gain = {}
    for key in ("swarm_ate_rmse_m", "per_robot_ate_rmse_m"):
        if without[key] is not None and with_uwb[key] is not None:
            gain[key] = 1.0 - with_uwb[key] / without[key]
    lines = []
    change = lambda g: ("unchanged" if round(100 * abs(g)) == 0 else
                        f"{100 * abs(g):.0f} % {'lower' if g >= 0 else 'higher'}")
    if "swarm_ate_rmse_m" in gain:
        lines.append(f"swarm ATE {change(gain['swarm_ate_rmse_m'])}")
    else:
        lines.append(f"robots in the world frame {with_uwb['robots_aligned']} / {with_uwb['robots']} with UWB, "
                     f"{without['robots_aligned']} / {without['robots']} without")
    if "per_robot_ate_rmse_m" in gain:
        lines.append(f"per-robot ATE {change(gain['per_robot_ate_rmse_m'])}")
    md += ["", f"Front end alone (the ratio's base): each robot's odometry aligned to its own truth over every "
               f"frame, pooled: {base:.3f} m.", "", "UWB against the run without it: " + "; ".join(lines) + "."]
    json.dump({"ablation": table, "uwb_gain": gain}, open(os.path.join(root, "report.json"), "w"), indent=2)
    open(os.path.join(root, "report.md"), "w").write("\n".join(md) + "\n")
    print("\n".join(md))


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--dataset")
    p.add_argument("--run")
    p.add_argument("--robots", type=int)
    p.add_argument("--eval")
    p.add_argument("--plot", help="colrio_plot executable (default: next to --eval)")
    p.add_argument("--loops", type=int, default=1)
    p.add_argument("--uwb", type=int, default=1)
    p.add_argument("--ablation")
    p.add_argument("--truth", help="folder of robot_<id>.tum ground truth (default: DATASET/ground_truth)")
    p.add_argument("--name", help="the mission's name in the report (default: the dataset folder's name)")
    args = p.parse_args()
    try:
        if args.ablation:
            ablation_report(args.ablation)
        else:
            if not all([args.dataset, args.run, args.robots, args.eval]):
                p.error("--dataset, --run, --robots and --eval are required for a mission report")
            mission_report(args)
    except (OSError, KeyError, ValueError, RuntimeError) as e:
        print(f"bench_report: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
