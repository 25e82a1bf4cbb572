"""Synthetic scenes with known truth, for tests, benchmarks and the demo."""

from facesynth.synth.scene import (
    MILD_EXPRESSIONS,
    SceneTruth,
    SyntheticScene,
    make_scene,
    make_subject,
    write_scene,
)

__all__ = ["MILD_EXPRESSIONS", "SceneTruth", "SyntheticScene", "make_scene", "make_subject", "write_scene"]
