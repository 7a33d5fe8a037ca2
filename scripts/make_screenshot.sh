#!/usr/bin/env bash
# Makes the README's screenshot of optix-track --render (docs/images/optix-track-render.png): renders a short
# simulated sequence with saved positions (optix-sim, trajectory four-points, which saves the corners and targets
# them in turn), tracks it with --render writing the guidance view beside each camera frame, and keeps the frame
# on which the active target is closest to 15 mm away (the target circle, the current pose and the zones all in
# view), scaled to 60 % and written as an 8-bit grey / palette PNG.
# Usage: scripts/make_screenshot.sh [OUTPUT_PNG]   (default docs/images/optix-track-render.png)
# Environment: OPTIX_BUILD_DIR (default <repo>/build; built with scripts/setup.sh's optix_setup when the tools
# are missing), OPTIX_JOBS. Needs ffmpeg.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"

output="${1:-$OPTIX_ROOT/docs/images/optix-track-render.png}"
tools="$OPTIX_BUILD_DIR/tools"
if [[ ! -x "$tools/optix-sim/optix-sim" || ! -x "$tools/optix-track/optix-track" ]]; then
  optix_setup
fi
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

optix_log "rendering a four-points sequence (optix-sim)"
"$tools/optix-sim/optix-sim" --out "$work/seq" --seed 3 --texture terrazzo --trajectory four-points \
  --region 120 --speed 40 --repetitions 1 --dwell 0.5 --fps 8 --size 644x482 --supersampling 2 \
  --threads "$OPTIX_JOBS" --quiet
optix_log "tracking with --render (optix-track)"
"$tools/optix-track/optix-track" --calib "$work/seq/calib.yaml" --input "$work/seq/frame_%06d.png" \
  --events "$work/seq/events.txt" --fps 8 --output "$work/poses.csv" --render "$work/view_%06d.png" --quiet

# columns: frame,t_s,x_mm,y_mm,yaw_deg,status,mode,inliers,target,target_dx_mm,target_dy_mm,target_distance_mm,...
frame="$(awk -F, 'NR > 1 && $9 != "" { d = $12 - 15; if (d < 0) d = -d; if (best == "" || d < best) { best = d; f = $1 } }
                  END { if (f == "") exit 1; print f }' "$work/poses.csv")" ||
  { optix_log "no frame with an active target in $work/poses.csv"; exit 1; }
view="$(printf "$work/view_%06d.png" "$frame")"
optix_log "frame $frame: $(awk -F, -v f="$frame" 'NR > 1 && $1 == f { print "target " $9 ", " $12 " mm, on_target " $14 }' "$work/poses.csv")"
mkdir -p "$(dirname "$output")"
ffmpeg -loglevel error -y -i "$view" -vf "scale=iw*0.6:-1:flags=area,format=pal8" "$output"
optix_log "wrote $output ($(stat -c %s "$output") bytes)"
