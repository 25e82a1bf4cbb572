#!/usr/bin/env bash
# Builds facesynth's wheel, the studio's front end inside it, into dist/ (or $1).
#   bash scripts/build-wheel.sh && pip install dist/facesynth-*.whl
# A wheel alone gives a working `facesynth`; pip takes its dependencies' newest versions within
# the package's ranges (add `-c constraints.txt` for the exact versions CI tests).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --demo
if [ ! -f src/facesynth/studio/static/index.html ]; then
    echo "facesynth: the studio's front end is not built (install Node.js and npm); no wheel written" >&2
    exit 1
fi
.venv/bin/python -m pip wheel --quiet --no-deps -w "${1:-dist}" .
ls "${1:-dist}"/facesynth-*.whl
