#!/usr/bin/env bash
# Sets everything up, then runs the main job: builds the real sample subject (UTwente subject1,
# five expressions, three photographs each, automatic landmarks) into a textured, animatable
# model; renders an animation morphing through the expressions (MP4); exports the subject as
# glTF (.glb, morph targets + that animation) and OBJ + MTL + PNG per expression.
# Safe to run again: finished build stages are not redone. Output: out/demo (or $1).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --demo
OUT="${1:-out/demo}"
FS=.venv/bin/facesynth
DATA=$(.venv/bin/python -c 'from facesynth.paths import data_root; print(data_root())')
PHOTOS="$DATA/data/utwente-3cam/subject1"
PROJECT="$OUT/subject1"
mkdir -p "$OUT"

# One rig of three cameras took every expression: its cameras are solved once for all five.
[ -f "$PROJECT/project.json" ] || "$FS" init "$PROJECT" --name subject1 --camera-model fixed-rig
for expr in neutral smile tongue-out tongue-side lips-pressed; do
    "$FS" add "$PROJECT" --expression "$expr" "$PHOTOS/$expr/left.jpg" "$PHOTOS/$expr/middle.jpg" \
        "$PHOTOS/$expr/right.jpg"
done
"$FS" build "$PROJECT"

# Two seconds per expression, eased in and out, back to the neutral at the end.
cat > "$OUT/timeline.json" <<'JSON'
{
  "format": "facesynth/timeline@1",
  "duration": 10.0,
  "fps": 24,
  "tracks": {
    "blend": [
      {"time": 0.0, "value": {"neutral": 1.0}},
      {"time": 2.0, "value": {"smile": 1.0}, "easing": [0.42, 0.0, 0.58, 1.0]},
      {"time": 4.0, "value": {"tongue-out": 1.0}, "easing": [0.42, 0.0, 0.58, 1.0]},
      {"time": 6.0, "value": {"tongue-side": 1.0}, "easing": [0.42, 0.0, 0.58, 1.0]},
      {"time": 8.0, "value": {"lips-pressed": 1.0}, "easing": [0.42, 0.0, 0.58, 1.0]},
      {"time": 10.0, "value": {"neutral": 1.0}, "easing": [0.42, 0.0, 0.58, 1.0]}
    ],
    "pose": [
      {"time": 0.0, "value": {"rotation_deg": [0, -15, 0], "translation": [0, 0, 0]}},
      {"time": 10.0, "value": {"rotation_deg": [0, 15, 0], "translation": [0, 0, 0]}}
    ]
  }
}
JSON
"$FS" animate "$OUT/timeline.json" --subject "$PROJECT/subject" -o "$OUT/subject1.mp4" --size 512
"$FS" export "$PROJECT" -o "$OUT/subject1.glb" --timeline "$OUT/timeline.json" --obj-dir "$OUT/obj"

echo
echo "facesynth demo: the files"
echo "  project (photos, per-expression annotations, cameras, mesh, textures): $PROJECT/"
echo "  build log:                         $PROJECT/build.log"
echo "  subject for blend / animate:       $PROJECT/subject/subject.json"
echo "  animation through the expressions: $OUT/subject1.mp4"
echo "  glTF 2.0 with morph targets:       $OUT/subject1.glb"
echo "  OBJ + MTL + PNG per expression:    $OUT/obj/<expression>/mesh.obj"
