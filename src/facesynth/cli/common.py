"""What the command modules share: the type of the ``facesynth`` parser's subcommands."""

from __future__ import annotations

import argparse
from typing import TypeAlias

__all__ = ["Subcommands"]

# What ``ArgumentParser.add_subparsers`` returns; argparse gives it no public name.
Subcommands: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"
