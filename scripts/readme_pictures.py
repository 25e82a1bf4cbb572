"""The README's pictures of a built subject: a turntable of the neutral, and every expression
with two blends of them (§4), rendered from the same camera.

Run after the demo (``bash scripts/demo.sh``):
``.venv/bin/python scripts/readme_pictures.py out/demo/subject1 -o docs/images``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from facesynth.expression import global_weights, regional_weights, render_blend
from facesynth.expression.io import load_subject
from facesynth.images import save_image
from facesynth.render import TexturedMesh, turntable
from facesynth.render.turntable import turntable_camera
from facesynth.template import load_template

SIZE = 256
TURNTABLE_AZIMUTHS = (-90.0, -45.0, 0.0, 45.0, 90.0, 180.0)
VIEW = (20.0, 5.0)  # azimuth, elevation of the expression pictures (degrees)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("project", type=Path, help="a built project (its subject/ folder is used)")
    parser.add_argument("-o", "--output", type=Path, default=Path("docs/images"), help="folder for the PNGs")
    args = parser.parse_args()
    template = load_template()
    subject = load_subject(args.project / "subject")
    args.output.mkdir(parents=True, exist_ok=True)
    neutral = subject.expressions[subject.neutral]
    mesh = TexturedMesh.from_template(template, neutral.vertices)
    strip = turntable(mesh, neutral.textures, azimuths_deg=TURNTABLE_AZIMUTHS, size=SIZE)
    save_image(args.output / "turntable.png", strip)

    lo, hi = neutral.vertices.min(axis=0), neutral.vertices.max(axis=0)
    camera = turntable_camera(0.5 * (lo + hi), 0.5 * float(hi[1] - lo[1]), *VIEW, size=SIZE)
    others = [n for n in subject.names if n != subject.neutral]
    panels = [
        render_blend(camera, subject, global_weights(subject, {n: 1.0}), mesh, background=0.5)
        for n in subject.names
    ]
    if len(others) >= 2:
        a, b = others[0], others[-1]
        panels.append(
            render_blend(camera, subject, global_weights(subject, {a: 0.5, b: 0.5}), mesh, background=0.5)
        )
        upper = {r: {a: 1.0} for r in ("eyes_left", "eyes_right", "forehead_left", "forehead_right")}
        panels.append(
            render_blend(camera, subject, regional_weights(subject, template, upper), mesh, background=0.5)
        )
    save_image(args.output / "expressions.png", np.concatenate(panels, axis=1))
    print(
        f"wrote {args.output / 'turntable.png'} and {args.output / 'expressions.png'} "
        f"({', '.join(subject.names)}"
        + (
            f", {others[0]} + {others[-1]} at 50 % each, {others[0]} on the eyes and forehead only)"
            if len(others) >= 2
            else ")"
        )
    )


if __name__ == "__main__":
    main()
