#!/usr/bin/env bash
# Bad-input audit of the tools (docs/reliability.md): every case runs a tool and checks the documented exit
# code and a one-line message naming the file (or option) and the problem, or the tracking status the frames
# must give. Cases already covered by test_optix_track / test_points_file / test_events are not repeated here.
# Usage: test_reliability_tools.sh OPTIX_TRACK OPTIX_SIM OPTIX_EVAL OPTIX_CALIBRATE
# (needs ffmpeg for the colour/16-bit/black images)
set -u
TRACK="$(realpath "$1")"
SIM="$(realpath "$2")"
EVAL="$(realpath "$3")"
CALIBRATE="$(realpath "$4")"
W="$(mktemp -d /tmp/optix_rel_tools.XXXXXX)"
trap 'rm -rf "$W"' EXIT
cd "$W" || exit 1
failures=0
fail() {
  echo "FAIL: $*" >&2
  failures=$((failures + 1))
}

# run EXPECTED_RC 'REGEX' ARGS...: the tool's exit code and its stderr; the error must be exactly one line.
run() {
  local expected="$1" regex="$2"
  shift 2
  "$TRACK" --quiet "$@" </dev/null >out.txt 2>err.txt
  local rc=$?
  if [[ $rc -ne $expected ]]; then fail "optix-track $* -> exit $rc, expected $expected: $(cat err.txt)"; return; fi
  if [[ -n "$regex" ]]; then
    local line
    line="$(grep 'optix-track: error' err.txt)"
    grep -Eq -- "$regex" <<<"$line" || fail "optix-track $*: message '$line' does not match '$regex'"
    # exactly one line on stderr: no codec, library or CLI11 line beside ours
    [[ $(wc -l <err.txt) -eq 1 ]] || fail "optix-track $*: not one line on stderr: $(cat err.txt)"
  fi
}

"$SIM" --out seq --size 322x241 --max-frames 12 --supersampling 1 --max-time-samples 1 --quiet ||
  { echo "optix-sim failed" >&2; exit 1; }
CAL=(--calib seq/calib.yaml)
PAT=(--input "seq/frame_%06d.png")

# --- calibration: corrupt, empty, a directory (missing and wrong size: test_optix_track) -> 4
printf 'camera_matrix: [1, 2\n' >corrupt.yaml
run 4 'corrupt\.yaml: .*(valid|parse|corrupt)' --calib corrupt.yaml "${PAT[@]}"
: >empty.yaml
run 4 'empty\.yaml: file is empty' --calib empty.yaml "${PAT[@]}"
sed '/^floor_distance_mm:/d' seq/calib.yaml >nofloor.yaml
run 4 'nofloor\.yaml: .*floor' --calib nofloor.yaml "${PAT[@]}"
sed 's/^floor_distance_mm: .*/floor_distance_mm: .nan/' seq/calib.yaml >nanfloor.yaml
run 4 'nanfloor\.yaml: .*floor_distance_mm' --calib nanfloor.yaml "${PAT[@]}"
# a calibration file from a newer OPTIX (format_version above the supported one) is refused, naming the file
sed '/^format_version:/d; 2a format_version: 99' seq/calib.yaml >newer.yaml
run 4 'newer\.yaml: written by a newer OPTIX \(calibration format_version 99 > supported 1\)' --calib newer.yaml \
  "${PAT[@]}"
# a matrix header that disagrees with its data (fuzz finding: rows given as a non-number)
sed '0,/^   rows: .*/s//   rows: x/' seq/calib.yaml >badrows.yaml
run 4 "badrows\.yaml: key 'camera_matrix': matrix 'rows' and 'cols' must be integers" --calib badrows.yaml \
  "${PAT[@]}"

# --- inputs -> 3: empty directory, pattern matching nothing, missing pattern directory, truncated image, corrupt
# and truncated video
mkdir emptydir
run 3 'emptydir: directory holds no images' "${CAL[@]}" --input emptydir
run 3 'seq/nothing_%06d\.png: no image' "${CAL[@]}" --input 'seq/nothing_%06d.png'
run 3 'nodir/f_%06d\.png: directory nodir .*does not exist' "${CAL[@]}" --input 'nodir/f_%06d.png'
mkdir trunc && head -c 3000 seq/frame_000000.png >trunc/a.png
run 3 'trunc/a\.png: cannot read image: truncated PNG' "${CAL[@]}" --input trunc
# one flipped byte inside the image data: the chunk CRC catches it before libpng sees the file
mkdir flipped && cp seq/frame_000000.png flipped/a.png
printf '\x55' | dd of=flipped/a.png bs=1 seek=2000 conv=notrunc status=none
run 3 'flipped/a\.png: cannot read image: corrupt PNG \(CRC mismatch' "${CAL[@]}" --input flipped
printf 'this is not a video' >bad.avi
run 3 'bad\.avi: cannot open as a video \(unknown format or corrupt file\)' "${CAL[@]}" --input bad.avi
ffmpeg -loglevel error -y -framerate 8 -i seq/frame_%06d.png -c:v ffv1 full.avi
# A video cut inside its header cannot be opened (3); one cut in its frame data (half of the file) tracks the
# frames before the cut, then exits 3 saying so. Either way one line of ours and nothing from FFmpeg/GStreamer.
head -c 2000 full.avi >cuthead.avi
run 3 'cuthead\.avi: cannot open as a video' "${CAL[@]}" --input cuthead.avi
head -c $(($(stat -c %s full.avi) / 2)) full.avi >cut.avi
run 3 'cut\.avi: video ends after [0-9]+ of the 12 frames its header declares \(truncated or damaged file' \
  "${CAL[@]}" --input cut.avi
rows=$(grep -c '^[0-9]' out.txt)
[[ $rows -ge 3 && $rows -lt 12 ]] || fail "cut video: $rows rows before the cut, expected 3..11: $(cat out.txt)"

# --- pixel formats: colour and 16-bit grey images are converted, tracked like grey 8-bit
for fmt in rgb24 gray16be; do
  mkdir "$fmt"
  for i in 0 1 2 3 4 5; do ffmpeg -loglevel error -y -i "seq/frame_00000$i.png" -pix_fmt "$fmt" "$fmt/f_$i.png"; done
  run 0 '' "${CAL[@]}" --input "$fmt"
  [[ $(grep -c ',ok,' out.txt) -eq 6 ]] || fail "$fmt frames not all tracked ok: $(cat out.txt)"
done

# --- numeric options of every tool: NaN / Inf / absurd -> exit 2 and one stderr line naming the option.
# Table: TOOL|REGEX the line must match|ARGS (the options are given after a valid command line of the tool).
printf 'frame,t_s,x_mm,y_mm,yaw_deg\n0,0,0,0,0\n1,0.1,1,0,0\n2,0.2,2,0,0\n' >truth.csv
declare -A BASE=(
  [track]="--quiet --calib seq/calib.yaml --input seq/frame_%06d.png"
  [sim]="--out simbad --max-frames 1 --size 80x60 --quiet"
  [eval]="--truth truth.csv --estimate truth.csv --quiet"
  [eval-optotrak]="optotrak --markers truth.csv --floor truth.csv --output o.csv"
  [calibrate]="intrinsics --board 9x6 --out c.yaml seq/frame_000000.png"
  [calibrate-scale]="scale --calib seq/calib.yaml --out c.yaml seq/frame_000000.png"
  [calibrate-floor]="floor --calib seq/calib.yaml --board 9x6 --square-mm 20 --out c.yaml seq/frame_000000.png"
)
declare -A EXE=([track]="$TRACK" [sim]="$SIM" [eval]="$EVAL" [eval-optotrak]="$EVAL" [calibrate]="$CALIBRATE"
  [calibrate-scale]="$CALIBRATE" [calibrate-floor]="$CALIBRATE")
numeric_cases='
track|--fps|--fps nan
track|--fps|--fps inf
track|--fps|--fps 1e30
track|--slow-ms|--slow-ms nan
track|--duration|--duration inf
track|--duration|--duration nan
track|--exposure-us|--exposure-us nan
track|--gain-db|--gain-db inf
track|--max-frames|--max-frames -1
track|--timeout-ms|--timeout-ms 0
track|--buffers|--buffers 1000
eval|--max-dt-s.*finite|--max-dt-s nan
eval|--max-dt-s.*finite|--max-dt-s inf
eval|--max-dt-s.*range|--max-dt-s -1
eval|--return-radius-mm|--return-radius-mm nan
eval|--return-radius-mm|--return-radius-mm 1e300
eval|--leave-radius-mm|--leave-radius-mm inf
eval|--envelope-min-distance-mm|--envelope-min-distance-mm nan
eval|--segments|--segments 100,nan
eval|--segments|--segments 1e300
eval|--rpe-step|--rpe-step 0
eval-optotrak|--heading-offset-deg|--heading-offset-deg nan
eval-optotrak|--plane-tolerance-mm|--plane-tolerance-mm inf
eval-optotrak|--reference|--reference 1,nan,2
sim|fps|--fps nan
sim|fps|--fps 1e30
sim|speed|--speed inf
sim|yaw|--yaw-rate nan
sim|--accel|--accel 1e300
sim|length|--length 1e30
sim|--dwell|--dwell inf
sim|--region|--region 1e300
sim|texel_mm|--texel-mm nan
sim|--photo-mm-per-px|--photo-mm-per-px nan
sim|contrast|--contrast nan
sim|optics_blur|--blur-sigma inf
sim|white_level|--white-level nan
sim|--full-well|--full-well 1e300
sim|--read-noise|--read-noise nan
sim|threads|--threads 100000
sim|tilt|--tilt nan
sim|--tilt-azimuth|--tilt-azimuth 1e300
sim|drop|--drop nan
sim|pivot|--pivot nan,0
sim|calibration error|--perturb-focal nan
sim|--perturb-distance|--perturb-distance 1e300
calibrate|--square-mm|--square-mm nan
calibrate|--square-mm|--square-mm 1e300
calibrate|--floor-distance-mm|--square-mm 20 --floor-distance-mm nan
calibrate|--model|--square-mm 20 --model 7
calibrate-scale|--target-mm|--target-mm inf
calibrate-scale|--thickness-mm|--target-mm 58 --thickness-mm nan
calibrate-floor|--thickness-mm|--thickness-mm 1e300
'
numeric_count=0
while IFS='|' read -r tool regex args; do
  [[ -n "$tool" ]] || continue
  numeric_count=$((numeric_count + 1))
  # shellcheck disable=SC2086
  "${EXE[$tool]}" ${BASE[$tool]} $args </dev/null >out.txt 2>err.txt
  rc=$?
  if [[ $rc -ne 2 ]]; then fail "$tool $args -> exit $rc, expected 2: $(cat err.txt)"; continue; fi
  [[ $(wc -l <err.txt) -eq 1 ]] || fail "$tool $args: not one line on stderr: $(cat err.txt)"
  grep -Eq -- "$regex" err.txt || fail "$tool $args: '$(cat err.txt)' does not match '$regex'"
done <<<"$numeric_cases"
[[ $numeric_count -ge 50 ]] || fail "numeric option table has only $numeric_count cases"

# --- points files at the tool: other calibration, newer version, truncated -> 3 naming the file
"$TRACK" --quiet "${CAL[@]}" "${PAT[@]}" --events <(echo "3 save A") --points p.json >/dev/null 2>err.txt ||
  fail "saving a point: $(cat err.txt)"
sed 's/^floor_distance_mm: .*/floor_distance_mm: 1.2e+02/' seq/calib.yaml >other.yaml
run 3 "p\.json'?: recorded with another calibration" --calib other.yaml "${PAT[@]}" --points p.json
sed 's/"version": *1/"version": 99/' p.json >newer.json
run 3 "newer\.json'?: written by a newer OPTIX" "${CAL[@]}" "${PAT[@]}" --points newer.json
head -c 2000 p.json >cut.json
run 3 "cut\.json'?: not valid JSON" "${CAL[@]}" "${PAT[@]}" --points cut.json
cmp -s <(head -c 2000 p.json) cut.json || fail "a refused points file was modified"

# --- live commands: unknown command and unknown target are one-line warnings; tracking goes on (exit 0)
printf 'target NOPE\nfly away\n' | "$TRACK" --quiet "${CAL[@]}" "${PAT[@]}" --commands - >out.txt 2>err.txt
rc=$?
[[ $rc -eq 0 ]] || fail "live commands: exit $rc"
grep -q "commands:2: unknown command 'fly'" err.txt || fail "unknown live command not reported: $(cat err.txt)"
grep -q "no saved position 'NOPE'" err.txt || fail "unknown target not reported: $(cat err.txt)"
[[ $(grep -c '^[0-9]' out.txt) -eq 12 ]] || fail "live commands: not every frame written"
"$TRACK" --quiet "${CAL[@]}" "${PAT[@]}" --events <(echo "2 target NOPE") >out.txt 2>err.txt ||
  fail "unknown target in events: exit $?"
grep -q "frame 2: target failed: .*no saved position 'NOPE'" err.txt || fail "event target not reported: $(cat err.txt)"

# --- black, saturated, uniform and textureless (heavily blurred) frames: status lost, the pose is held (no
# jump), tracking resumes on the floor afterwards
mkdir bad
for i in 0 1 2 3 4 5; do cp "seq/frame_00000$i.png" "bad/f_0$i.png"; done
f=seq/frame_000006.png
ffmpeg -loglevel error -y -i $f -vf "format=gray,geq=lum='0'" bad/f_10.png
ffmpeg -loglevel error -y -i $f -vf "format=gray,geq=lum='255'" bad/f_11.png
ffmpeg -loglevel error -y -i $f -vf "format=gray,geq=lum='128'" bad/f_12.png
ffmpeg -loglevel error -y -i $f -vf "format=gray,gblur=sigma=40" bad/f_13.png
for i in 6 7 8 9; do cp "seq/frame_00000$i.png" "bad/f_2$i.png"; done
run 0 '' "${CAL[@]}" --input bad
# columns: frame,t_s,x_mm,y_mm,yaw_deg,status,...
awk -F, 'NR > 1 && $1 >= 6 && $1 <= 9 && $6 != "lost" { print "frame " $1 " status " $6; bad = 1 }
         NR > 1 && $1 >= 6 && $1 <= 9 && ($3 != hx || $4 != hy || $5 != hyaw) { print "frame " $1 " moved"; bad = 1 }
         NR > 1 && $1 == 5 { hx = $3; hy = $4; hyaw = $5 }
         NR > 1 && $1 >= 10 && $6 == "ok" { resumed = 1 }
         END { if (!resumed) print "never resumed"; exit bad || !resumed }' out.txt >awk.txt ||
  fail "bad frames: $(cat awk.txt)"

if [[ $failures -ne 0 ]]; then
  echo "$failures failure(s)" >&2
  exit 1
fi
echo "all reliability tool cases passed"
