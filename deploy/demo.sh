#!/usr/bin/env bash
# The main job: installs the dependencies, builds, simulates the ugv3_campus scenario (three ground
# robots on a campus, once; the dataset is kept in out/data), runs the central server and the three
# robots as separate processes over DDS, and prints the accuracy report (deploy/bench.sh).
# Usage: deploy/demo.sh [bench.sh options, e.g. --out DIR]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
case "${1:-}" in -h|--help) sed -n '2,5p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;; esac
"$ROOT/deploy/install-deps.sh"
exec "$ROOT/deploy/bench.sh" ugv3_campus "$@"
