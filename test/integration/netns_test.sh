#!/usr/bin/env bash
# deploy/netns/run.sh end to end: a short mission (two robots, 20 s of simulated campus data) with
# the server and each robot in its own network namespace behind a tbf rate limit. Checks that
# every keyframe crossed the namespaces, that the kernel shaped the traffic, and that nothing the
# script created is left behind. Also checks that a QoS variant (deploy/tools/qos_variant.py)
# loads in Fast DDS with the changed settings. Skips (exit 77) without root or network namespaces.
set -euo pipefail
ROOT="$1" BUILD="$2"
[ "$(id -u)" = 0 ] || { echo "SKIP: needs root"; exit 77; }
probe="colrio_probe_$$"
ip netns add "$probe" 2>/dev/null || { echo "SKIP: cannot create network namespaces here"; exit 77; }
ip netns del "$probe"

work="$(mktemp -d /tmp/colrio_netns_XXXXXX)"
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

# A QoS variant: the changed settings are in the file, and Fast DDS loads it.
python3 "$ROOT/deploy/tools/qos_variant.py" --base "$ROOT/qos/colrio_profiles.xml" --out "$work/variant.xml" \
  max_message_size=8000 heartbeat_ms=150 lease_s=3
grep -q '<maxMessageSize>8000</maxMessageSize>' "$work/variant.xml" || fail "variant lacks maxMessageSize"
grep -q '<nanosec>150000000</nanosec>' "$work/variant.xml" || fail "variant lacks the heartbeat period"
if python3 "$ROOT/deploy/tools/qos_variant.py" --base "$ROOT/qos/colrio_profiles.xml" --out "$work/bad.xml" \
     heartbeat_ms=-1 2> "$work/bad.log"; then fail "a negative heartbeat was accepted"; fi
grep -q "must be positive" "$work/bad.log" || fail "no clear error for a negative setting: $(cat "$work/bad.log")"
timeout -s INT 3 "$BUILD/central_server/central_server" --profiles "$work/variant.xml" --domain $((RANDOM % 100 + 120)) \
  --out "$work/variant_server" > "$work/variant_server.log" 2>&1 || true
grep -q "wrote" "$work/variant_server.log" || fail "central_server did not run with the variant: $(tail -5 "$work/variant_server.log")"

# The mission in namespaces. 2 Mbit/s per node: shaped, but enough for 20 s at full speed.
before="$(ip netns list | wc -l)"
BUILD_DIR="$BUILD" "$ROOT/deploy/netns/run.sh" --rate 2mbit --robots 2 ugv3_campus --duration 20 \
  --no-loops --data "$work/data" --out "$work/run" > "$work/netns.log" 2>&1 \
  || fail "netns run failed: $(tail -20 "$work/netns.log")"
after="$(ip netns list | wc -l)"
[ "$before" = "$after" ] || fail "namespaces left behind: $(ip netns list)"
python3 - "$work/run/report.json" <<'PY' || fail "report: $(cat "$work/run/report.md")"
import json, sys
r = json.load(open(sys.argv[1]))
for x in r["robots"]:
    assert x["keyframes_sent"] > 5, x
    assert x["keyframes_received"] == x["keyframes_sent"], x
    assert x["keyframe_transit_ms_median"] is not None and x["keyframe_transit_ms_median"] >= 0, x
PY
grep -q "netns: r0: Sent [1-9][0-9]* bytes" "$work/netns.log" || fail "no tbf statistics: $(grep netns: "$work/netns.log")"
echo "netns mission: $(grep -c . "$work/run/server/keyframes.csv") keyframe lines; $(grep 'netns: r0' "$work/netns.log")"
