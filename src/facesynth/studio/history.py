"""Undo and redo of annotation edits: every saved version of each expression's annotations."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

__all__ = ["EditHistory"]

MAX_STEPS = 200


@dataclass
class _Stack:
    undo: list[bytes | None] = field(default_factory=list)
    redo: list[bytes | None] = field(default_factory=list)


class EditHistory:
    """Per expression, the file contents before each edit (``None``: the file did not exist).
    Kept in memory for the server's lifetime; the files themselves are the saved state."""

    def __init__(self) -> None:
        self._stacks: dict[str, _Stack] = {}
        self._lock = threading.Lock()

    def record(self, key: str, before: bytes | None) -> None:
        with self._lock:
            st = self._stacks.setdefault(key, _Stack())
            st.undo.append(before)
            del st.undo[:-MAX_STEPS]
            st.redo.clear()

    def undo(self, key: str, current: bytes | None) -> tuple[bool, bytes | None]:
        """(there was something to undo, the contents to restore)."""
        return self._step(key, current, redo=False)

    def redo(self, key: str, current: bytes | None) -> tuple[bool, bytes | None]:
        """(there was something to redo, the contents to restore)."""
        return self._step(key, current, redo=True)

    def _step(self, key: str, current: bytes | None, *, redo: bool) -> tuple[bool, bytes | None]:
        with self._lock:
            st = self._stacks.get(key)
            if st is None:
                return False, None
            source, target = (st.redo, st.undo) if redo else (st.undo, st.redo)
            if not source:
                return False, None
            target.append(current)
            return True, source.pop()

    def depth(self, key: str) -> tuple[int, int]:
        st = self._stacks.get(key)
        return (len(st.undo), len(st.redo)) if st else (0, 0)
