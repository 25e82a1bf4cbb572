#!/usr/bin/env bash
# Sets up everything facesynth needs in ./.venv; safe to run any number of times.
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON="${PYTHON:-python3.11}"
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3
if ! "$PYTHON" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
    echo "facesynth needs Python 3.11 (found $("$PYTHON" --version 2>&1))" >&2
    exit 1
fi

if [ ! -x .venv/bin/python ]; then
    "$PYTHON" -m venv .venv
fi

# Reinstall only when the pinned dependencies changed since the last successful install.
stamp=.venv/.facesynth-installed
want=$(sha256sum pyproject.toml | cut -d' ' -f1)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ] || ! .venv/bin/python -c 'import facesynth' 2>/dev/null; then
    .venv/bin/python -m pip install --quiet --upgrade pip
    .venv/bin/python -m pip install --quiet -e ".[dev]"
    echo "$want" > "$stamp"
fi

# The Khronos glTF validator (npm), used by the tests of the .glb export.
if ! command -v npm >/dev/null 2>&1; then
    if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
        apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq nodejs npm >/dev/null
    else
        echo "facesynth: npm not found; install Node.js (for the glTF validator the tests use)" >&2
        exit 1
    fi
fi
validator=tools/gltf-validator
vstamp=$validator/node_modules/.facesynth-installed
vwant=$(sha256sum $validator/package-lock.json | cut -d' ' -f1)
if [ ! -f "$vstamp" ] || [ "$(cat "$vstamp")" != "$vwant" ]; then
    npm ci --prefix $validator --no-audit --no-fund --silent
    echo "$vwant" > "$vstamp"
fi

# The studio's front end (TypeScript + three.js), built into src/facesynth/studio/static.
web=src/facesynth/studio/web
wstamp=$web/node_modules/.facesynth-installed
wwant=$(sha256sum $web/package-lock.json | cut -d' ' -f1)
if [ ! -f "$wstamp" ] || [ "$(cat "$wstamp")" != "$wwant" ]; then
    npm ci --prefix $web --no-audit --no-fund --silent
    echo "$wwant" > "$wstamp"
fi
bstamp=src/facesynth/studio/static/.facesynth-built
bwant=$(cat $web/package-lock.json $web/index.html $web/vite.config.ts $web/tsconfig.json $web/src/* | sha256sum | cut -d' ' -f1)
if [ ! -f "$bstamp" ] || [ "$(cat "$bstamp")" != "$bwant" ]; then
    npm run --prefix $web --silent build >/dev/null
    echo "$bwant" > "$bstamp"
fi

# Debian's Chromium for the studio's browser tests (Playwright drives it; it cannot download one).
if ! command -v chromium >/dev/null 2>&1; then
    if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
        apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
    else
        echo "facesynth: chromium not found; install Debian's chromium package (for the studio's browser tests)" >&2
        exit 1
    fi
fi
