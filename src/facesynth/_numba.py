"""numba, configured once: compiled kernels are cached under facesynth's cache folder.

numba caches next to the source by default, which may be read-only (an installed package).
"""

from __future__ import annotations

import os

from facesynth.paths import cache_dir

os.environ.setdefault("NUMBA_CACHE_DIR", str(cache_dir() / "numba"))

import numba

__all__ = ["numba"]
