"""Expression blending timings (§4): evaluating a blend and rendering a blended frame.

* a blend of 8 expressions with per-vertex weights on 26,719 vertices (target <= 2 ms), against
  the plain numpy expression ``einsum("ev,evc->vc")``;
* one 512² frame of a blend of 8 textured expressions (target <= 150 ms);
* with ``--video``: a 10 s, 30 fps, 512² MP4 of an 8-expression timeline (target <= 90 s).

Run: ``.venv/bin/python benchmarks/bench_expression.py``
"""

from __future__ import annotations

import sys
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np

from _timing import median_seconds
from facesynth.camera import Camera
from facesynth.expression import blend_vertices, render_blend, synthetic_subject
from facesynth.render import TexturedMesh
from facesynth.rotation import view_direction, view_rotation
from facesynth.template import load_template


def main() -> None:
    template = load_template()
    subject = synthetic_subject(0, textures=True)
    W = np.random.default_rng(0).dirichlet(np.ones(8), subject.n_vertices).T.copy()
    blend_vertices(subject, W)
    ours = median_seconds(partial(blend_vertices, subject, W), repeat=51)
    ref = median_seconds(partial(np.einsum, "ev,evc->vc", W, subject.stacked), repeat=21)
    print(f"blend of 8 expressions, 26,719 vertices: {1e3 * ours:.2f} ms (target 2); numpy einsum "
          f"{1e3 * ref:.2f} ms ({ref / ours:.1f}x)")  # fmt: skip
    mesh = TexturedMesh.from_template(template)
    R = view_rotation(15.0, 5.0)
    cam = Camera.centred(
        R, -R @ (np.array([0.0, 2.0, 4.0]) + 55.0 * view_direction(15.0, 5.0)), 1500.0, 512, 512
    )
    render_blend(cam, subject, W, mesh)
    frame = median_seconds(partial(render_blend, cam, subject, W, mesh), repeat=5)
    print(f"one 512² frame, 8 textured expressions (2x2 supersampled): {1e3 * frame:.0f} ms (target 150)")
    frame1 = median_seconds(partial(render_blend, cam, subject, W, mesh, supersample=1), repeat=5)
    print(f"  without supersampling: {1e3 * frame1:.0f} ms")
    # Eight distinct texture sets, as photographed expressions have.
    from facesynth.expression import Expression, Subject

    distinct = Subject(
        "distinct",
        {
            n: Expression(n, e.vertices, {k: v.copy() for k, v in e.textures.items()})
            for n, e in subject.expressions.items()
        },
    )
    render_blend(cam, distinct, W, mesh)
    frame8 = median_seconds(partial(render_blend, cam, distinct, W, mesh), repeat=5)
    print(f"  with 8 distinct texture sets (2x2 supersampled): {1e3 * frame8:.0f} ms")
    if "--video" in sys.argv:
        import tempfile
        import time

        from facesynth.animation import EASE_IN_OUT, Keyframe, Timeline, render_frames, write_animation

        names = subject.names[1:]
        keys = [Keyframe(1.25 * k, {names[k % len(names)]: 1.0}, EASE_IN_OUT) for k in range(9)]
        gaze = [Keyframe(0.0, [0.0, 0.0]), Keyframe(5.0, [20.0, 5.0]), Keyframe(10.0, [-15.0, 0.0])]
        timeline = Timeline(10.0, {"blend": keys, "gaze": gaze}, fps=30.0)
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            n = write_animation(
                Path(tmp) / "a.mp4", render_frames(timeline, subject, template, size=512), 30.0
            )
            elapsed = time.perf_counter() - start
        print(f"10 s at 30 fps, 512² MP4 ({n} frames): {elapsed:.1f} s (target 90)")


if __name__ == "__main__":
    main()
