"""One line for a person when the operating system refuses (disk full, read-only folder, a file
where a folder should be): what failed, on which file, and what to do. Used by ``main()`` and
the studio's server instead of a traceback."""

from __future__ import annotations

import errno

__all__ = ["describe_os_error"]

_ADVICE = {
    errno.ENOSPC: "the disk is full: free some space, then run it again (nothing was half-written)",
    errno.EDQUOT: "the disk quota is used up: free some space, then run it again",
    errno.EROFS: "the folder is on a read-only disk: choose another folder",
    errno.EACCES: "permission denied: choose a folder you may write to, or change its permissions",
    errno.EPERM: "not permitted: choose a folder you may write to, or change its permissions",
    errno.ENOTDIR: "a file is where a folder is needed: give a folder's path",
    errno.EISDIR: "a folder is where a file is needed: give a file's path",
    errno.EEXIST: "a file is already there: move it or give another path",
    errno.ENOENT: "no such file or folder",
}


def describe_os_error(exc: OSError) -> str:
    """``exc`` as one line: the file it concerns (when known), the system's words, advice."""
    where = exc.filename if exc.filename is not None else None
    words = exc.strerror or str(exc)
    advice = _ADVICE.get(exc.errno) if exc.errno is not None else None
    line = f"{where}: {words}" if where is not None else words
    return f"{line} ({advice})" if advice else line
