#!/usr/bin/env bash
# Accuracy benchmark: optix-sim -> optix-track (both modes) -> optix-eval over a matrix of trajectories, floor
# textures and disturbances; prints one markdown table (thesis Table 10 / Fig. 50 beside ours) and writes every
# run's files under the output directory. See docs/evaluation.md.
set -euo pipefail

usage() {
  cat <<'EOF'
Usage: bench/run_accuracy.sh --out DIR [options]

Runs, for every trajectory x texture x disturbance:
  optix-sim   renders frames, groundtruth.csv, calibration, events.txt, manifest.json
  optix-track tracks the frames in each --modes (default: optix thesis), replaying the events
  optix-eval  compares with the truth: drift, RPE, repositioning, ASTM F2554 statistics, SVG plots
and prints `optix-eval table` over all reports (also written to DIR/accuracy.md).

Options:
  --out DIR             output directory (required); one sub-directory per condition
  --quick               small matrix: straight and side-to-side, terrazzo, no disturbance, 400 mm paths,
                        644x482 images
  --trajectories "A B"  trajectories (default: every thesis pattern: straight rotation side-to-side
                        in-and-out oblique four-points random)
  --textures "A B"      floor textures (default: speckle terrazzo epoxy)
  --disturbances "A B"  disturbance sets, '+' joins several (default: none tilt+height lighting occlusion):
                          none       nothing
                          tilt       0.7 deg static mount tilt (in calib.yaml) + 0.15 deg wobble
                          height     floor wave 0.8 mm + 2 bumps/m^2 of 1 mm
                          lighting   5 % flicker + 2 specular hot spots
                          occlusion  2 paper sheets, 5 blood spots, 3 textureless patches, 15 % drape
                          frames     5 % dropped + 5 % duplicated frames
                          realistic  optix-sim --preset realistic
  --modes "A B"         optix-track modes (default: optix thesis)
  --speed-mm-s S        base speed (default: simulator default, 40 mm/s; --quick: 80)
  --size WxH            image size (default: the thesis camera, 1288x964; --quick: 644x482)
  --fps F               frame rate (default: simulator default)
  --seed N              simulator seed (default: 1)
  --sim-arg ARG         extra argument for optix-sim (repeatable)
  --track-arg ARG       extra argument for optix-track (repeatable)
  --bin DIR             directory holding optix-sim, optix-track, optix-eval (default: newest build*/tools/*/ in
                        the repository, then PATH)
  --keep-frames         keep the rendered frames (deleted after tracking by default)
  -h, --help            this text

Exit status: 0 all runs evaluated; 1 some run failed (listed at the end; its logs are in its directory);
2 bad arguments or a tool not found.
EOF
}

ORIGINAL_ARGS=("$@")
OUT="" QUICK=0 KEEP=0 BIN="" SEED=1 SPEED="" FPS="" SIZE=""
TRAJECTORIES="straight rotation side-to-side in-and-out oblique four-points random"
TEXTURES="speckle terrazzo epoxy"
DISTURBANCES="none tilt+height lighting occlusion"
MODES="optix thesis"
SIM_ARGS=() TRACK_ARGS=()
SET_T=0 SET_X=0 SET_D=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --out) OUT="$2"; shift 2 ;;
    --quick) QUICK=1; shift ;;
    --trajectories) TRAJECTORIES="$2"; SET_T=1; shift 2 ;;
    --textures) TEXTURES="$2"; SET_X=1; shift 2 ;;
    --disturbances) DISTURBANCES="$2"; SET_D=1; shift 2 ;;
    --modes) MODES="$2"; shift 2 ;;
    --speed-mm-s) SPEED="$2"; shift 2 ;;
    --fps) FPS="$2"; shift 2 ;;
    --size) SIZE="$2"; shift 2 ;;
    --seed) SEED="$2"; shift 2 ;;
    --sim-arg) SIM_ARGS+=("$2"); shift 2 ;;
    --track-arg) TRACK_ARGS+=("$2"); shift 2 ;;
    --bin) BIN="$2"; shift 2 ;;
    --keep-frames) KEEP=1; shift ;;
    -h|--help) usage; exit 0 ;;
    *) echo "run_accuracy.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[[ -n "$OUT" ]] || { echo "run_accuracy.sh: --out DIR is required (see --help)" >&2; exit 2; }
if [[ $QUICK -eq 1 ]]; then
  [[ $SET_T -eq 1 ]] || TRAJECTORIES="straight side-to-side"
  [[ $SET_X -eq 1 ]] || TEXTURES="terrazzo"
  [[ $SET_D -eq 1 ]] || DISTURBANCES="none"
  [[ -n "$SPEED" ]] || SPEED=80
  [[ -n "$SIZE" ]] || SIZE=644x482
fi

disturbance_flags() {  # disturbance_flags SET -> optix-sim flags, one per line
  local part
  IFS='+' read -ra parts <<<"$1"
  for part in "${parts[@]}"; do
    case "$part" in
      none) ;;
      tilt) printf '%s\n' --tilt 0.7 --wobble 0.15 ;;
      height) printf '%s\n' --floor-wave 0.8 --bumps 2 --bump-height 1 ;;
      lighting) printf '%s\n' --flicker 0.05 --hot-spots 2 ;;
      occlusion) printf '%s\n' --paper 2 --blood 5 --textureless 3 --drape 0.15 ;;
      frames) printf '%s\n' --drop 0.05 --duplicate 0.05 ;;
      realistic) printf '%s\n' --preset realistic ;;
      *) return 1 ;;
    esac
  done
}
for disturbance in $DISTURBANCES; do
  disturbance_flags "$disturbance" >/dev/null ||
    { echo "run_accuracy.sh: unknown disturbance set '$disturbance' (see --help)" >&2; exit 2; }
done

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
find_tool() {  # find_tool NAME -> path
  local name="$1" candidate
  if [[ -n "$BIN" ]]; then
    [[ -x "$BIN/$name" ]] && { echo "$BIN/$name"; return 0; }
    return 1
  fi
  candidate="$(ls -t "$ROOT"/build*/tools/"$name"/"$name" 2>/dev/null | head -n 1 || true)"
  [[ -n "$candidate" && -x "$candidate" ]] && { echo "$candidate"; return 0; }
  command -v "$name" 2>/dev/null && return 0
  return 1
}
SIM="$(find_tool optix-sim)" || { echo "run_accuracy.sh: optix-sim not found (build it, or pass --bin DIR)" >&2; exit 2; }
TRACK="$(find_tool optix-track)" || { echo "run_accuracy.sh: optix-track not found (build it, or pass --bin DIR)" >&2; exit 2; }
EVAL="$(find_tool optix-eval)" || { echo "run_accuracy.sh: optix-eval not found (build it, or pass --bin DIR)" >&2; exit 2; }

mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"
FAILED=()
REPORTS=()
START_ALL=$SECONDS
echo "accuracy benchmark -> $OUT" >&2
echo "  optix-sim:   $SIM" >&2
echo "  optix-track: $TRACK" >&2
echo "  optix-eval:  $EVAL" >&2

for trajectory in $TRAJECTORIES; do
  for texture in $TEXTURES; do
    for disturbance in $DISTURBANCES; do
      name="${trajectory}_${texture}_${disturbance}"
      run="$OUT/$name"
      sim="$run/sim"
      rm -rf "$run"
      mkdir -p "$sim"
      sim_cmd=("$SIM" --trajectory "$trajectory" --texture "$texture" --seed "$SEED" --out "$sim" --quiet)
      mapfile -t dflags < <(disturbance_flags "$disturbance")
      sim_cmd+=("${dflags[@]+"${dflags[@]}"}")
      [[ -z "$SPEED" ]] || sim_cmd+=(--speed "$SPEED")
      [[ -z "$FPS" ]] || sim_cmd+=(--fps "$FPS")
      [[ -z "$SIZE" ]] || sim_cmd+=(--size "$SIZE")
      [[ $QUICK -eq 0 ]] || sim_cmd+=(--length 400 --repetitions 1 --dwell 0.5)
      sim_cmd+=("${SIM_ARGS[@]+"${SIM_ARGS[@]}"}")
      echo "[$name] rendering: ${sim_cmd[*]}" >&2
      t0=$SECONDS
      if ! "${sim_cmd[@]}" >"$run/sim.log" 2>&1; then
        echo "[$name] optix-sim failed (see $run/sim.log): $(tail -n 1 "$run/sim.log")" >&2
        FAILED+=("$name (optix-sim)")
        continue
      fi
      echo "[$name] rendered in $((SECONDS - t0)) s" >&2
      for f in groundtruth.csv manifest.json events.txt; do [[ -f "$sim/$f" ]] && cp "$sim/$f" "$run/$f"; done
      calib="$sim/calib.yaml"
      frames="$sim/frame_000000.png"
      if [[ ! -f "$calib" || ! -f "$frames" || ! -f "$run/groundtruth.csv" ]]; then
        echo "[$name] optix-sim output lacks calib.yaml, frame_000000.png or groundtruth.csv in $sim" >&2
        FAILED+=("$name (simulator output)")
        continue
      fi
      pattern="$sim/frame_%06d.png"
      sim_fps="$(jq -r '.fps // empty' "$run/manifest.json" 2>/dev/null || true)"
      fps_args=()
      [[ -z "$sim_fps" ]] || fps_args=(--fps "$sim_fps")
      events_args=()
      [[ -f "$run/events.txt" ]] && events_args=(--events "$run/events.txt")
      for mode in $MODES; do
        mkdir -p "$run/$mode"
        t0=$SECONDS
        track_cmd=("$TRACK" --calib "$calib" --input "$pattern" "${events_args[@]+"${events_args[@]}"}"
                   "${fps_args[@]+"${fps_args[@]}"}" --output "$run/$mode/poses.csv" --stats "$run/$mode/stats.json" --mode "$mode" --quiet
                   "${TRACK_ARGS[@]+"${TRACK_ARGS[@]}"}")
        if ! "${track_cmd[@]}" >"$run/$mode/track.log" 2>&1; then
          echo "[$name/$mode] optix-track failed (see $run/$mode/track.log): $(tail -n 1 "$run/$mode/track.log")" >&2
          FAILED+=("$name/$mode (optix-track)")
          continue
        fi
        track_s=$((SECONDS - t0))
        if ! "$EVAL" --truth "$run/groundtruth.csv" --estimate "$run/$mode/poses.csv" "${events_args[@]+"${events_args[@]}"}" \
            --manifest "$sim/manifest.json" --report "$run/$mode/report.json" --plot "$run/$mode/plots" \
            --condition "mode=$mode" --condition "run=$name/$mode" \
            --condition "trajectory=$trajectory" --condition "texture=$texture" --condition "disturbances=$disturbance" --condition "seed=$SEED" >"$run/$mode/eval.txt" 2>"$run/$mode/eval.log"; then
          echo "[$name/$mode] optix-eval failed: $(tail -n 1 "$run/$mode/eval.log")" >&2
          FAILED+=("$name/$mode (optix-eval)")
          continue
        fi
        REPORTS+=("$run/$mode/report.json")
        drift="$(grep -m1 'translation drift' "$run/$mode/eval.txt" | awk '{print $(NF-1)}')"
        echo "[$name/$mode] tracked in ${track_s} s, translation drift ${drift} %" >&2
      done
      [[ $KEEP -eq 1 ]] || find "$sim" -name 'frame_*.png' -delete
    done
  done
done

{
  echo "# OPTIX accuracy benchmark"
  echo
  echo "Generated by \`bench/run_accuracy.sh$(printf ' %q' "${ORIGINAL_ARGS[@]+"${ORIGINAL_ARGS[@]}"}")\` on $(date -u +%Y-%m-%dT%H:%MZ),"
  echo "$(uname -sm), $(nproc) CPUs, commit $(git -C "$ROOT" rev-parse --short HEAD 2>/dev/null || echo unknown),"
  echo "$((SECONDS - START_ALL)) s in all. Translation drift = final error / path length; envelope = max error/distance"
  echo "past 100 mm; reposition = mean ± sd over frames back within 1 mm of a saved position."
  echo
  if [[ ${#REPORTS[@]} -gt 0 ]]; then "$EVAL" table "${REPORTS[@]}"; fi
  if [[ ${#FAILED[@]} -gt 0 ]]; then
    echo
    echo "Failed runs: ${FAILED[*]}"
  fi
} >"$OUT/accuracy.md"
cat "$OUT/accuracy.md"
[[ ${#FAILED[@]} -eq 0 ]]
