"""Versions of the documents the studio edits (annotations, timeline, design), as HTTP ETags.

A GET answers the file's version in ``ETag``; a PUT that names it in ``If-Match`` is saved only
over that version (else 409), so of two edits made from the same version the second is refused
instead of silently replacing the first.
"""

from __future__ import annotations

import hashlib

__all__ = ["version_of"]


def version_of(data: bytes | None) -> str:
    """The ETag of a saved document's bytes (``"none"`` for a file not written yet)."""
    if data is None:
        return '"none"'
    return '"' + hashlib.sha256(data).hexdigest()[:32] + '"'
