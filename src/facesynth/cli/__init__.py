"""The ``facesynth`` command: one module per command group, assembled in :mod:`facesynth.cli.app`.

``pose``, ``fit``, ``texture`` + ``render`` (one stage each, on files), ``subject`` (demo-subject,
blend, animate), ``synthetic`` (synth, demo: the only module that imports :mod:`facesynth.synth`),
``project`` (init, add, build, locate, export, calibrate, self-calibrate) and ``studio``.
"""

from facesynth.cli.app import build_parser, main

__all__ = ["build_parser", "main"]
