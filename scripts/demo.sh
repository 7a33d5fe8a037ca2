#!/usr/bin/env bash
# The demo command: installs missing Debian packages (as root), builds incrementally, then shows the tools.
# Exit code: 0 on success, non-zero when the set-up or a tool fails.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"

optix_setup

# Every tool that this build produced answers --version.
found=0
for exe in "$OPTIX_BUILD_DIR"/tools/*/optix-*; do
  [[ -f "$exe" && -x "$exe" ]] || continue
  found=1
  printf '%-16s ' "$(basename "$exe")"
  "$exe" --version
done
if [[ $found -eq 0 ]]; then
  optix_log "no tools were built"
  exit 1
fi
