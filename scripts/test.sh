#!/usr/bin/env bash
# The test command: installs missing Debian packages (as root), builds incrementally with warnings as errors,
# and runs the whole test suite with ctest. Exit code: 0 when everything passed, non-zero otherwise.
# Extra arguments go to ctest (e.g. scripts/test.sh -R calibration).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"

optix_setup
cd "$OPTIX_BUILD_DIR"
optix_log "running the test suite"
ctest --output-on-failure -j2 "$@"
optix_log "all tests passed"
