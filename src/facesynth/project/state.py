"""Build state: what each stage was computed from, so an interrupted build resumes.

``PROJECT/expressions/EXPR/build.json`` records, per finished stage, a digest of its inputs
(photograph bytes, settings, the files of earlier stages) and of each file it wrote. A stage is
up to date when its inputs digest is unchanged and every output still has its recorded digest;
anything else (a new photograph, a changed setting, an edited or deleted file, a stage that was
killed before it recorded itself) makes it run again. Outputs are written atomically before the
state records them, so a kill at any moment leaves either the old or the new, never half.

It also remembers, apart from the stages (a failed stage is forgotten, this is not), the digests of
the files the build wrote where a user may put a file of their own (``annotations.json``), each
noted *before* the file is written: a file the build wrote is never taken for the user's, whatever
happened after it was written.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from facesynth.fileio import atomic_write_json

__all__ = ["BuildState", "digest_files", "digest_json", "file_digest"]

# How many of the build's versions of one file are remembered (an edit that happens to restore
# an older generated version is then still the build's).
GENERATED_KEPT = 16

STATE_FORMAT = "facesynth/build-state@1"
# Bumped when a stage's algorithm changes in a way that should redo old builds.
PIPELINE_VERSION = "1"


def file_digest(path: Path) -> str | None:
    """SHA-256 of a file's bytes, or None when it does not exist."""
    try:
        h = hashlib.sha256()
        with open(path, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
        return h.hexdigest()
    except FileNotFoundError:
        return None


def digest_json(value: Any) -> str:
    return hashlib.sha256(json.dumps(value, sort_keys=True, default=str).encode()).hexdigest()


def digest_files(paths: Iterable[Path], extra: Any = None) -> str:
    return digest_json(
        {"files": [file_digest(p) for p in paths], "extra": extra, "version": PIPELINE_VERSION}
    )


class BuildState:
    """The stages recorded in one expression's ``build.json`` (a small mutable ledger)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.stages: dict[str, dict[str, Any]] = {}
        # view -> which stages used the photograph and, where some did not, why.
        self.photos: dict[str, dict[str, Any]] = {}
        # file name -> digests of the versions of it the build wrote (oldest first)
        self.generated: dict[str, list[str]] = {}
        doc = self._read()
        if doc is not None:
            self.stages = doc["stages"]
            if isinstance(doc.get("photos"), dict):
                self.photos = doc["photos"]
            self.generated = _generated_of(doc)

    def _read(self) -> dict[str, Any] | None:
        try:
            doc = json.loads(self.path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None  # no state, or a damaged one: every stage is redone
        ok = isinstance(doc, dict) and doc.get("format") == STATE_FORMAT
        return doc if ok and isinstance(doc.get("stages"), dict) else None

    def note_generated(self, name: str, digest: str) -> None:
        """Remember that the build is about to write ``digest``'s content to the file ``name``
        (beside ``build.json``): call before writing it."""
        kept = [d for d in self.generated.get(name, []) if d != digest]
        self.generated[name] = [*kept, digest][-GENERATED_KEPT:]
        self._write()

    def is_generated(self, name: str) -> bool:
        """Whether the file ``name`` (beside ``build.json``) holds what the build wrote there (it
        exists, and its digest was noted or recorded as a stage's output)."""
        digest = file_digest(self.path.parent / name)
        if digest is None:
            return False
        recorded = {(rec.get("outputs") or {}).get(name) for rec in self.stages.values()}
        return digest in self.generated.get(name, []) or digest in recorded

    def up_to_date(self, stage: str, inputs: str) -> bool:
        rec = self.stages.get(stage)
        if not rec or rec.get("inputs") != inputs:
            return False
        outputs = rec.get("outputs") or {}
        return all(file_digest(self.path.parent / name) == d for name, d in outputs.items())

    def recorded_output(self, stage: str, name: str) -> str | None:
        rec = self.stages.get(stage) or {}
        out = (rec.get("outputs") or {}).get(name)
        return out if isinstance(out, str) else None

    def record(
        self, stage: str, inputs: str, outputs: Iterable[str], info: Mapping[str, Any] | None = None
    ) -> None:
        self.stages[stage] = {
            "inputs": inputs,
            "outputs": {name: file_digest(self.path.parent / name) for name in outputs},
            **dict(info or {}),
        }
        self._write()

    def set_photos(self, photos: Mapping[str, Mapping[str, Any]]) -> None:
        """Record, per photograph, the stages that used it and why the others did not."""
        new = {v: dict(u) for v, u in photos.items()}
        if new != self.photos:
            self.photos = new
            self._write()

    def _write(self) -> None:
        # Another BuildState of the same file may have noted a generated file since this one
        # was read: keep both's notes.
        on_disk = self._read()
        if on_disk is not None:
            for name, digests in _generated_of(on_disk).items():
                mine = self.generated.get(name, [])
                self.generated[name] = ([d for d in digests if d not in mine] + mine)[-GENERATED_KEPT:]
        doc: dict[str, Any] = {"format": STATE_FORMAT, "stages": self.stages}
        if self.photos:
            doc["photos"] = self.photos
        if self.generated:
            doc["generated"] = self.generated
        atomic_write_json(self.path, doc)

    def forget(self, stage: str) -> None:
        if self.stages.pop(stage, None) is not None:
            self._write()


def _generated_of(doc: dict[str, Any]) -> dict[str, list[str]]:
    raw = doc.get("generated")
    if not isinstance(raw, dict):
        return {}
    return {
        str(name): [d for d in digests if isinstance(d, str)]
        for name, digests in raw.items()
        if isinstance(digests, list)
    }
