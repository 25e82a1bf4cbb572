"""What the command modules share: the type of the ``facesynth`` parser's subcommands."""

from __future__ import annotations

import argparse
from typing import TypeAlias

__all__ = ["UNIT_NAMES", "UNIT_SCALE", "Subcommands"]

# What ``ArgumentParser.add_subparsers`` returns; argparse gives it no public name.
Subcommands: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"

# facesynth's own files are in centimetres (DESIGN.md); a mesh export may be asked for in metres.
UNIT_SCALE = {"cm": 1.0, "m": 0.01}
UNIT_NAMES = {"cm": "centimetres", "m": "metres"}
