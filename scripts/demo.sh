#!/usr/bin/env bash
# Sets everything up, then runs the main job: pose recovery on a generated scene,
# printing each recovered camera against the truth.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/facesynth demo "$@"
