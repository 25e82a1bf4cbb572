"""Atomic file writes and versioned JSON documents.

Every file facesynth saves goes through :func:`atomic_write_bytes`: the data is written to a
temporary file in the destination folder, flushed to disk, then renamed over the target, so a
crash mid-write never leaves a truncated file where the user's data was. The file gets the
permissions an ordinary write would give it: an existing file's, else ``0666`` less the umask
(the temporary file itself is created ``0600``).
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from facesynth.errors import FormatError

__all__ = ["atomic_write_bytes", "atomic_write_json", "read_versioned_json"]


def _umask() -> int:
    """The process's umask (read without changing it where Linux says it, else set and reset)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _mode_for(target: Path) -> int:
    try:
        return target.stat().st_mode & 0o7777
    except FileNotFoundError:
        return 0o666 & ~_umask()


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    mode = _mode_for(target)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        os.fchmod(fd, mode)
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def json_bytes(document: dict[str, Any]) -> bytes:
    """``document`` serialized as :func:`atomic_write_json` writes it (indented, UTF-8)."""
    return (json.dumps(document, indent=2, allow_nan=False) + "\n").encode("utf-8")


def atomic_write_json(path: str | os.PathLike[str], document: dict[str, Any]) -> None:
    """Serialize ``document`` as indented JSON and write it atomically."""
    atomic_write_bytes(path, json_bytes(document))


def read_versioned_json(path: str | os.PathLike[str], expected_format: str) -> dict[str, Any]:
    """Read a JSON document and check its ``"format"`` field equals ``expected_format``.

    Raises:
        FormatError: the file is missing, is not JSON, is not an object, or has another format
            (an unknown version of the same format is named as such).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FormatError(f"{p}: no such file") from None
    except OSError as exc:
        raise FormatError(f"{p}: cannot read ({exc.strerror})") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(f"{p}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    check_format(doc, expected_format, where=str(p))
    return doc  # type: ignore[no-any-return]


def check_format(doc: object, expected_format: str, where: str) -> None:
    """Raise :class:`FormatError` unless ``doc`` is an object with the expected ``format``."""
    if not isinstance(doc, dict):
        raise FormatError(f"{where}: expected a JSON object with format {expected_format!r}")
    found = doc.get("format")
    if found == expected_format:
        return
    name, _, _ = expected_format.partition("@")
    if isinstance(found, str) and found.partition("@")[0] == name:
        raise FormatError(
            f"{where}: unsupported version {found!r} (this facesynth reads {expected_format!r})"
        )
    raise FormatError(f"{where}: format is {found!r}, expected {expected_format!r}")
