#!/usr/bin/env python3
"""Tabulates a deploy/qos-sweep.sh run: one row per mission from its report.json and logs, into
sweep.json and sweep.md in the sweep directory.

  qos_sweep_report.py SWEEP_DIR
"""
import json
import os
import re
import sys


def row(sweep, name, link, variant, setting):
    run = os.path.join(sweep, name)
    report = json.load(open(os.path.join(run, "report.json")))
    robots = report["robots"]
    server_log = open(os.path.join(run, "server.log")).read()
    data_s = max((r["data_s"] for r in robots), default=0.0)
    server_link = report.get("server_link") or {}
    return {
        "run": name,
        "link": link,
        "qos": variant,
        "qos_setting": setting,
        "keyframes_sent": sum(r["keyframes_sent"] for r in robots),
        "keyframes_received": sum(r["keyframes_received"] for r in robots),
        "transit_ms_median": report["keyframe_transit_ms_median"],
        "transit_ms_p95": report["keyframe_transit_ms_p95"],
        "transit_ms_max": report["keyframe_transit_ms_max"],
        # Whether the pose parts fall behind as the run goes on (bench_report: first and last 60 s).
        "transit_trend": report.get("keyframe_transit_trend") or {},
        "cloud_transit_ms_p95": report.get("cloud_transit_ms_p95"),
        "clouds_dropped": report.get("clouds_dropped"),
        "clouds_coarsened": report.get("clouds_coarsened"),
        "robot_wire_overhead": report.get("robot_wire_overhead"),
        # Mean over the robots, and the server, over each process's life.
        "robot_wire_kBps": (sum(r["wire_kBps"] for r in robots) / len(robots)
                            if robots and all(r.get("wire_kBps") is not None for r in robots) else None),
        "server_wire_kBps": (server_link["bytes_sent"] / 1e3 / report["server_uptime_s"]
                             if server_link and report.get("server_uptime_s") else None),
        "datagrams_lost": sum((r["link"] or {}).get("dropped_loss", 0) + (r["link"] or {}).get("dropped_queue", 0)
                              for r in robots) + server_link.get("dropped_loss", 0) + server_link.get("dropped_queue", 0),
        # A robot seen leaving while it was running: the liveliness lease expired on this link.
        "robot_left_events": len(re.findall(r"robot \d+ left", server_log)),
        "odometry_pooled_ate_m": report["odometry_pooled_ate_rmse_m"],
        "swarm_ate_m": report["swarm_ate_rmse_m"],
        "data_s": data_s,
    }


def fmt(value, digits=1):
    return "-" if value is None else f"{value:.{digits}f}"


def main(argv):
    if len(argv) != 1 or argv[0] in ("-h", "--help"):
        print(__doc__.strip())
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    sweep = argv[0]
    rows = []
    for line in open(os.path.join(sweep, "runs.tsv")):
        name, link, variant, setting = line.rstrip("\n").split("\t")
        rows.append(row(sweep, name, link, variant, setting))
    # Accuracy against the clean run of the same sweep, when there is one and every robot joined.
    clean = next((r["swarm_ate_m"] for r in rows if r["run"] == "clean.shipped"), None)
    for r in rows:
        r["swarm_ate_vs_clean"] = r["swarm_ate_m"] / clean if clean and r["swarm_ate_m"] is not None else None
    json.dump(rows, open(os.path.join(sweep, "sweep.json"), "w"), indent=2)
    md = ["| run | link (every process) | QoS | keyframes sent / received | transit ms median / p95 / max | "
          "p95 ms first / last | cloud transit p95 ms | clouds dropped / coarsened | "
          "wire / payload | robot wire kB/s | server wire kB/s | datagrams lost | robots seen leaving | "
          "swarm ATE m (vs clean) |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ate = "-" if r["swarm_ate_m"] is None else f"{r['swarm_ate_m']:.3f}"
        if r["swarm_ate_vs_clean"] is not None:
            ate += f" ({r['swarm_ate_vs_clean']:.2f})"
        md.append(f"| {r['run']} | `{r['link']}` | {r['qos_setting']} | {r['keyframes_sent']} / {r['keyframes_received']} | "
                  f"{fmt(r['transit_ms_median'])} / {fmt(r['transit_ms_p95'])} / {fmt(r['transit_ms_max'])} | "
                  f"{fmt(r['transit_trend'].get('first_p95_ms'), 0)} / {fmt(r['transit_trend'].get('last_p95_ms'), 0)} | "
                  f"{fmt(r['cloud_transit_ms_p95'], 0)} | {r['clouds_dropped']} / {r['clouds_coarsened']} | "
                  f"{fmt(r['robot_wire_overhead'], 2)} | {fmt(r['robot_wire_kBps'])} | {fmt(r['server_wire_kBps'])} | "
                  f"{r['datagrams_lost']} | {r['robot_left_events']} | {ate} |")
    open(os.path.join(sweep, "sweep.md"), "w").write("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
