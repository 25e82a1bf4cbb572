"""Synthetic scenes with known truth, for tests, benchmarks and the demo."""

from facesynth.synth.scene import SceneTruth, SyntheticScene, make_scene, make_subject, write_scene

__all__ = ["SceneTruth", "SyntheticScene", "make_scene", "make_subject", "write_scene"]
