"""An on-disk cache of parsed files, so the 2.5 MB template OBJ is parsed once, not per call.

Entries are ``.npz`` archives in :func:`facesynth.paths.cache_dir`, keyed by the source file's
resolved path, size and modification time and by a format version: editing or replacing the
source invalidates its entry. A cache that cannot be written (read-only home) is skipped.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from facesynth.fileio import atomic_write_bytes
from facesynth.paths import cache_dir

__all__ = ["cached_arrays"]

# Bump when the parsed layout changes, so stale entries are ignored.
CACHE_VERSION = 1

Arrays = dict[str, NDArray[np.generic]]


def _key(source: Path, kind: str) -> str:
    st = source.stat()
    ident = f"{CACHE_VERSION}|{kind}|{source.resolve()}|{st.st_size}|{st.st_mtime_ns}"
    return hashlib.sha256(ident.encode()).hexdigest()[:32]


def cached_arrays(source: Path, kind: str, build: Callable[[], Arrays]) -> Arrays:
    """The arrays ``build()`` derives from ``source``, read from the cache when still valid."""
    entry = cache_dir() / f"{source.stem}-{kind}-{_key(source, kind)}.npz"
    if entry.is_file():
        try:
            with np.load(entry, allow_pickle=False) as data:
                return {name: data[name] for name in data.files}
        except (OSError, ValueError, zipfile.BadZipFile, EOFError):
            pass  # corrupt or truncated entry: rebuild it below
    arrays = build()
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)  # type: ignore[arg-type]
    # No writable cache is still correct, just slower next time.
    with contextlib.suppress(OSError):
        atomic_write_bytes(entry, buffer.getvalue())
    return arrays
