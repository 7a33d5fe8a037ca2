#!/usr/bin/env bash
# The demo command: installs missing Debian packages (as root), builds incrementally, renders a short simulated
# floor sequence with exact ground truth (optix-sim), tracks it (optix-track) and compares (optix-eval): prints
# the estimated and the true final pose and the drift.
# Usage: scripts/demo.sh [OUTPUT_DIR]   (default: <build>/demo). Exit code: 0 on success, non-zero on failure.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"

optix_setup
tools="$OPTIX_BUILD_DIR/tools"
out="${1:-$OPTIX_BUILD_DIR/demo}"
mkdir -p "$out"
for exe in optix-sim optix-track optix-eval; do
  printf '%-12s %s\n' "$exe" "$("$tools/$exe/$exe" --version)"
done

optix_log "rendering: terrazzo floor, oblique repositioning pattern (translate + rotate), realistic disturbances"
"$tools/optix-sim/optix-sim" --out "$out/sequence" --seed 7 --texture terrazzo --trajectory oblique \
  --length 300 --rotation 15 --repetitions 1 --speed 100 --fps 15 --size 644x482 --preset realistic \
  --threads "$OPTIX_JOBS" --quiet
optix_log "tracking with optix-track (mode optix)"
"$tools/optix-track/optix-track" --calib "$out/sequence/calib.yaml" --input "$out/sequence/frame_%06d.png" \
  --events "$out/sequence/events.txt" --fps 15 --output "$out/poses.csv" --quiet

final_pose() {  # last data row of a CSV: x_mm, y_mm, yaw_deg
  tail -n 1 "$1" | awk -F, '{printf "x = %9.3f mm   y = %9.3f mm   yaw = %8.4f deg", $3, $4, $5}'
}
echo
echo "final pose, true:      $(final_pose "$out/sequence/groundtruth.csv")"
echo "final pose, estimated: $(final_pose "$out/poses.csv")"
echo
"$tools/optix-eval/optix-eval" --truth "$out/sequence/groundtruth.csv" --estimate "$out/poses.csv" \
  --events "$out/sequence/events.txt" --report "$out/report.json" --plot "$out/plots"
echo
optix_log "outputs in $out (frames, groundtruth.csv, poses.csv, report.json, plots/)"
