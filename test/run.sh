#!/usr/bin/env bash
# Installs dependencies, builds, and runs every test through CTest. Extra arguments go to ctest
# (for example: test/run.sh -L unit, or -R Integration).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/deploy/install-deps.sh"
"$ROOT/deploy/build.sh"
cd "${BUILD_DIR:-$ROOT/build}"
ctest --output-on-failure --timeout 600 -j "${CTEST_JOBS:-2}" "$@"
