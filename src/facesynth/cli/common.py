"""What the command modules share: the type of the ``facesynth`` parser's subcommands."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeAlias

__all__ = ["UNIT_NAMES", "UNIT_SCALE", "Subcommands", "counted", "done_of", "print_report", "steps"]

# What ``ArgumentParser.add_subparsers`` returns; argparse gives it no public name.
Subcommands: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"

# facesynth's own files are in centimetres (DESIGN.md); a mesh export may be asked for in metres.
UNIT_SCALE = {"cm": 1.0, "m": 0.01}
UNIT_NAMES = {"cm": "centimetres", "m": "metres"}


def print_report(doc: dict[str, Any]) -> None:
    """A command's ``--json`` summary: one JSON document on stdout (nothing else is printed there)."""
    print(json.dumps(doc, indent=1))


def _terminal_bar(desc: str, total: int | None, enabled: bool) -> Any:
    """A tqdm bar on stderr, or None when not ``enabled`` (``--quiet``/``--json``) or stderr is
    not a terminal (tqdm still writes to a pipe, which fills logs with bars)."""
    if not enabled or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="step", file=sys.stderr, leave=False)


@contextmanager
def steps(total: int, desc: str, *, enabled: bool = True) -> Iterator[Callable[[str], None]]:
    """A progress bar (:func:`_terminal_bar`) for a command of ``total`` steps; yields
    ``step(label)``, which names the step starting now and counts the one before as done (a
    no-op without a bar)."""
    bar = _terminal_bar(desc, total, enabled)
    if bar is None:
        yield lambda label: None
        return
    started = False

    def step(label: str) -> None:
        nonlocal started
        if started:
            bar.update(1)
        started = True
        bar.set_postfix_str(label)

    try:
        yield step
    finally:
        bar.close()


def done_of(progress: Callable[[str, int, int], None] | None, label: str) -> Callable[[int, int], None]:
    """A ``progress(done, total)`` callback (what the batch functions call) feeding a
    :func:`counted` bar, or doing nothing without one."""

    def report(done: int, total: int) -> None:
        if progress is not None:
            progress(label, done, total)

    return report


@contextmanager
def counted(desc: str, *, enabled: bool = True) -> Iterator[Callable[[str, int, int], None] | None]:
    """A progress bar (:func:`_terminal_bar`) for work that reports ``progress(label, done,
    total)`` itself (e.g. :func:`facesynth.export.write_glb`); yields that callback, or None."""
    bar = _terminal_bar(desc, None, enabled)
    if bar is None:
        yield None
        return

    def progress(label: str, done: int, total: int) -> None:
        bar.total = total
        bar.n = done
        bar.set_postfix_str(label)

    try:
        yield progress
    finally:
        bar.close()
