"""A synthetic subject without photographs, for tests and the demo: the template plus random
identity modes, in the paper's eight expressions composed from ICT-FaceKit's ARKit shapes."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from facesynth.expression.model import Expression, Subject
from facesynth.template import Template, load_template
from facesynth.template.shape_model import compose_shape, random_identity

__all__ = ["EXPRESSION_RECIPES", "synthetic_subject"]

# The paper's expressions (§4, Figure 6) as ICT shape weights.
EXPRESSION_RECIPES: dict[str, dict[str, float]] = {
    "neutral": {},
    "happy": {"mouthSmile_L": 0.8, "mouthSmile_R": 0.8, "cheekSquint_L": 0.4, "cheekSquint_R": 0.4,
              "eyeSquint_L": 0.2, "eyeSquint_R": 0.2},
    "amused": {"mouthSmile_L": 0.5, "mouthSmile_R": 0.5, "jawOpen": 0.15, "browInnerUp_L": 0.2,
               "browInnerUp_R": 0.2},
    "angry": {"browDown_L": 0.9, "browDown_R": 0.9, "noseSneer_L": 0.4, "noseSneer_R": 0.4,
              "mouthPress_L": 0.5, "mouthPress_R": 0.5, "eyeSquint_L": 0.3, "eyeSquint_R": 0.3},
    "surprised": {"browInnerUp_L": 0.8, "browInnerUp_R": 0.8, "browOuterUp_L": 0.8, "browOuterUp_R": 0.8,
                  "eyeWide_L": 0.7, "eyeWide_R": 0.7, "jawOpen": 0.45},
    "sad": {"browInnerUp_L": 0.7, "browInnerUp_R": 0.7, "mouthFrown_L": 0.7, "mouthFrown_R": 0.7,
            "mouthShrugLower": 0.3},
    "sleepy": {"eyeBlink_L": 0.6, "eyeBlink_R": 0.6, "browDown_L": 0.2, "browDown_R": 0.2, "jawOpen": 0.1},
    "pained": {"browDown_L": 0.5, "browDown_R": 0.5, "browInnerUp_L": 0.5, "browInnerUp_R": 0.5,
               "eyeSquint_L": 0.7, "eyeSquint_R": 0.7, "mouthStretch_L": 0.5, "mouthStretch_R": 0.5,
               "noseSneer_L": 0.3, "noseSneer_R": 0.3},
}  # fmt: skip


def synthetic_subject(
    seed: int = 0,
    *,
    name: str | None = None,
    template: Template | None = None,
    textures: bool = False,
    texture_size: int = 512,
) -> Subject:
    """A random person (identity modes ~ N(0, 1)) in the eight expressions of
    :data:`EXPRESSION_RECIPES`; with ``textures``, each wears the procedural skin of
    :func:`facesynth.expression.skin.procedural_skin` (one texture per ICT material)."""
    tmpl = load_template() if template is None else template
    identity = compose_shape(tmpl, random_identity(np.random.default_rng(seed)))
    skin: dict[str, NDArray[np.float32]] = {}
    if textures:
        from facesynth.expression.skin import procedural_skin
        from facesynth.render import TexturedMesh

        mesh = TexturedMesh.from_template(tmpl, identity)
        skin = procedural_skin(mesh, dict(tmpl.polylines), texture_size, seed)
    expressions = {}
    for expr, recipe in EXPRESSION_RECIPES.items():
        v = compose_shape(tmpl, expression=recipe, base=identity)
        expressions[expr] = Expression(expr, v, skin)  # one skin object: shaded once per frame
    return Subject(name or f"synthetic-{seed}", expressions, neutral="neutral")
