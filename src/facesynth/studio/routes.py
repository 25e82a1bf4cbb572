"""The studio's routes for what the browser renders and designs: template and subject geometry,
textures, wireframe overlays, the design panel (sliders and painting), timeline sampling for
playback, and exports (video, GLB) run as background jobs."""

from __future__ import annotations

import json
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

import numpy as np
from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse, JSONResponse, Response

from facesynth.errors import InputError, NotFoundError, ProjectError
from facesynth.project import load_project
from facesynth.project.layout import EXPORT_FILES, ProjectFiles
from facesynth.project.model import check_name
from facesynth.studio.design import PaintSession, design_weights, rig_pose, validate_design
from facesynth.studio.jobs import Job, JobRunner
from facesynth.studio.scene import SceneCache, b64
from facesynth.studio.versions import version_of

__all__ = ["studio_router"]

DESIGN_KEY = ":design"
MAX_SAMPLE_FRAMES = 20_000
# A rig shape's displacements below this are not sent to the browser (10 micrometres, invisible):
# the 52 shapes then hold 338k moved vertices (5.4 MB) on nersemble-074's rig.
RIG_DELTA_FLOOR_CM = 1e-3


def _weights_response(W: np.ndarray, names: list[str]) -> Response:
    """(E, V) float32 little-endian bytes; the expression order in ``X-Expressions``."""
    return Response(
        np.ascontiguousarray(W, dtype="<f4").tobytes(),
        media_type="application/octet-stream",
        headers={"X-Expressions": json.dumps(names), "X-Shape": f"{W.shape[0]},{W.shape[1]}"},
    )


def studio_router(
    root: Path,
    jobs: JobRunner,
    json_body: Callable[..., Awaitable[Any]],
    save_edit: Callable[[Path, str, dict[str, Any], str | None], JSONResponse],
) -> APIRouter:
    """Routes over the project at ``root``; ``json_body`` and ``save_edit`` are the app's helpers
    (bounded JSON parsing with 4xx answers; atomic saves with undo)."""
    router = APIRouter()
    files = ProjectFiles(root)
    scene = SceneCache(root)
    paint: dict[str, PaintSession] = {}

    def paint_session() -> PaintSession:
        subject = scene.subject()
        session = paint.get("current")
        if session is None or session.canvas.subject is not subject:
            session = paint["current"] = PaintSession(root, subject)
        return session

    def load_design() -> dict[str, Any]:
        names = list(scene.subject().names)
        path = files.design
        if path.is_file():
            try:
                design = validate_design(json.loads(path.read_text()), names)
            except (ValueError, InputError):
                pass  # from another subject or damaged: the panel starts afresh, saved on the next edit
            else:
                if design["mode"] == "rig" and scene.rig() is None:
                    design["mode"] = "global"  # the rig is gone or stale: the blend's sliders
                return design
        return validate_design({}, names)

    @router.get("/api/template/geometry")
    def template_geometry() -> dict[str, Any]:
        return scene.template_geometry()

    @router.get("/api/subject/geometry")
    def subject_geometry() -> dict[str, Any]:
        return scene.subject_geometry()

    @router.get("/api/subject/files/{name}")
    def subject_file(name: str) -> Response:
        check_name(Path(name).stem, "file name")
        if name not in scene.subject_files():
            return JSONResponse({"error": f"the subject has no texture {name!r}"}, status_code=404)
        return FileResponse(files.subject / name, media_type="image/png")

    @router.get("/api/expressions/{expression}/overlay/{view}")
    def overlay(expression: str, view: str) -> Response:
        project = load_project(root)
        project.require(check_name(expression, "expression"))
        check_name(view, "view")
        try:
            return JSONResponse(scene.overlay(project.folder(expression), view))
        except ProjectError as exc:
            return JSONResponse({"error": str(exc)}, status_code=404)

    @router.get("/api/expressions/{expression}/mask_outline/{view}")
    def mask_outline_route(expression: str, view: str) -> Response:
        """The outline of the photograph's person mask (the build's or the user's own
        ``masks/VIEW.png``) as (S, 4) pixel segments, like the overlay."""
        from facesynth.masks import mask_outline

        project = load_project(root)
        entry = project.require(check_name(expression, "expression"))
        check_name(view, "view")
        folder = project.folder(expression)
        if view not in entry.photos or not folder.mask(view).is_file():
            return JSONResponse(
                {"error": f"{expression!r} has no person mask for {view!r} yet"}, status_code=404
            )
        from facesynth.images import image_size

        width, height = image_size(project.photo_path(entry.photos[view]))
        segments = mask_outline(folder.load_mask(view, width, height))
        return JSONResponse({"view": view, "width": width, "height": height, "segments": b64(segments)})

    @router.get("/api/expressions/{expression}/view_textures")
    def view_textures(expression: str, size: int = 512) -> Response:
        """Per-photograph face textures with their blend weights, and the photographs'
        directions, for view-dependent rendering (§3.3); computed on first use."""
        from facesynth.project.view_textures import expression_view_textures

        check_name(expression, "expression")
        if size not in (256, 512, 1024):
            raise InputError("size: expected 256, 512 or 1024")
        try:
            vt = expression_view_textures(root, expression, size=size)
        except ProjectError as exc:
            return JSONResponse({"error": str(exc)}, status_code=404)
        version = vt.image.stat().st_mtime_ns  # a new URL when they are recomputed (no stale cache)
        return JSONResponse(
            {
                "url": f"/api/expressions/{expression}/view_textures.png?size={size}&v={version}",
                "views": list(vt.views),
                "directions": [list(d) for d in vt.directions],
                "size": vt.size,
            }
        )

    @router.get("/api/expressions/{expression}/view_textures.png")
    def view_textures_png(expression: str, size: int = 512) -> Response:
        project = load_project(root)
        project.require(check_name(expression, "expression"))
        if size not in (256, 512, 1024):
            raise InputError("size: expected 256, 512 or 1024")
        path, _ = project.folder(expression).view_textures(size)
        if not path.is_file():
            return JSONResponse({"error": "not computed yet: ask for /view_textures first"}, status_code=404)
        return FileResponse(path, media_type="image/png")

    @router.get("/api/expressions/{expression}/transfer")
    def transfer(expression: str) -> Response:
        """The marks flagged for review when this expression's annotations were transferred (§5)."""
        project = load_project(root)
        project.require(check_name(expression, "expression"))
        doc = project.folder(expression).load_transfer_report()
        source = doc.get("source")
        points: list[Any] = []
        if isinstance(source, str) and source in project.expressions:
            src = project.folder(source).annotations
            if src.is_file():
                points = json.loads(src.read_text()).get("points", [])
        for mark in doc.get("flagged", []):
            # Where the mark was in the source expression: the place to look when reviewing it.
            if mark.get("kind") == "point" and 0 <= int(mark.get("index", -1)) < len(points):
                p = points[int(mark["index"])]
                mark["vertex"], mark["label"] = p.get("vertex"), p.get("label")
                mark["guess"] = p.get("at", {}).get(mark.get("image"))
        return JSONResponse(doc)

    @router.get("/api/design")
    def get_design() -> Response:
        path = files.design
        data = path.read_bytes() if path.is_file() else None
        return JSONResponse(load_design(), headers={"ETag": version_of(data)})

    @router.put("/api/design")
    async def put_design(request: Request) -> Response:
        doc = validate_design(await json_body(request, "design"), list(scene.subject().names))
        return await run_in_threadpool(
            save_edit, files.design, DESIGN_KEY, doc, request.headers.get("if-match")
        )

    @router.get("/api/design/weights")
    def get_design_weights() -> Response:
        """The design's (E, V) weights as float32 bytes (§4, §4.1, §4.2)."""
        subject = scene.subject()
        design = load_design()
        W = design_weights(design, subject, scene.template, paint_session().canvas.weights, scene.rig())
        return _weights_response(W, list(subject.names))

    @router.get("/api/rig")
    def get_rig() -> dict[str, Any]:
        """Whether the project has a (current) rig, and its sliders' names (ARKit's 52)."""
        from facesynth.rig import ARKIT_NAMES

        return {"ready": scene.rig() is not None, "names": list(ARKIT_NAMES)}

    @router.get("/api/design/positions")
    def get_design_positions() -> Response:
        """The rig posed by the design's ARKit sliders: (V, 3) float32 bytes (the rig mode)."""
        design = load_design()
        if design["mode"] != "rig":
            return JSONResponse({"error": "design: positions come from the rig mode"}, status_code=409)
        vertices, _ = rig_pose(design, scene.rig())
        return Response(
            np.ascontiguousarray(vertices, dtype="<f4").tobytes(),
            media_type="application/octet-stream",
            headers={"X-Shape": f"{vertices.shape[0]},3"},
        )

    @router.post("/api/design/paint")
    async def paint_stroke(request: Request) -> Response:
        """One brush stroke (§4.2); answers the touched vertices and their new weights."""
        session = paint_session()
        idx, cols = session.stroke(await json_body(request, "paint"))
        return JSONResponse(
            {
                "touched": len(idx),
                "indices": b64(idx, np.uint32),
                "weights": b64(cols),
                "names": session.names,
            }
        )

    @router.post("/api/design/paint/{which}")
    def paint_step(which: str) -> Response:
        session = paint_session()
        if which == "reset":
            session.reset()
            return JSONResponse({"reset": True})
        if which not in ("undo", "redo"):
            return JSONResponse({"error": f"paint: no action {which!r} (undo, redo, reset)"}, status_code=404)
        if not session.step(which):
            return JSONResponse({"error": f"nothing to {which} in the painting"}, status_code=409)
        return JSONResponse({which: True})

    @router.post("/api/timeline/sample")
    async def sample_timeline(request: Request) -> Response:
        """The timeline (the body's ``timeline``, else the saved one) sampled at ``fps`` for
        playback: per frame the subject's (E,) weight column, head pose and gaze."""
        from facesynth.animation.timeline import Timeline
        from facesynth.expression import weight_column

        doc = await json_body(request, "sample", empty={})
        if not isinstance(doc, dict):
            raise InputError("sample: expected {'timeline': {...}, 'fps': 30}")
        source = doc.get("timeline")
        if source is None:
            path = files.timeline
            if not path.is_file():
                raise InputError("sample: the project has no timeline yet and none was given")
            source = json.loads(path.read_text())
        timeline = Timeline.from_json(source, where="timeline")
        fps = doc.get("fps", timeline.fps)
        if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not 1 <= fps <= 120:
            raise InputError("sample.fps: expected 1..120 frames per second")
        times = timeline.frame_times(float(fps))
        if len(times) > MAX_SAMPLE_FRAMES:
            raise InputError(f"sample: {len(times)} frames is more than {MAX_SAMPLE_FRAMES}; lower the fps")
        subject = scene.subject()
        subject.require(timeline.expression_names())
        states = [timeline.sample(float(t)) for t in times]
        doc = {
            "fps": float(fps),
            "duration": timeline.duration,
            "names": list(subject.names),
            "times": times.tolist(),
            "weights": [weight_column(subject, s.weights).tolist() for s in states],
            "rotation_deg": [np.asarray(s.rotation_deg).tolist() for s in states],
            "translation": [np.asarray(s.translation).tolist() for s in states],
            "gaze_deg": [np.asarray(s.gaze_deg).tolist() for s in states],
        }
        if timeline.tracks.get("rig"):
            # A take: per frame the rig's 52 ARKit weights (the browser poses the rig with
            # /api/rig/deltas) and, as the textures' weights, the captured expressions' shares.
            from facesynth.rig import ARKIT_NAMES, arkit_weights_to_ict
            from facesynth.rig.render import texture_weights

            rig = scene.rig()
            if rig is None:
                raise InputError(
                    "sample: the timeline has a rig track and the project no current rig (run facesynth rig)"
                )
            doc["rig_names"] = list(ARKIT_NAMES)
            doc["rig"] = [[float(s.rig_weights.get(n, 0.0)) for n in ARKIT_NAMES] for s in states]
            doc["weights"] = [
                texture_weights(rig, subject, arkit_weights_to_ict(s.rig_weights, rig.names)).tolist()
                for s in states
            ]
        return JSONResponse(doc)

    @router.get("/api/rig/deltas")
    def get_rig_deltas() -> dict[str, Any]:
        """The rig's 52 ARKit shapes for the browser to pose it in real time: per shape (in
        ARKit's order) the vertices it moves (by more than :data:`RIG_DELTA_FLOOR_CM`) and their (n, 3)
        displacements (cm), base64 as the geometry's."""
        from facesynth.rig import ARKIT_NAMES

        rig = scene.rig()
        if rig is None:
            raise NotFoundError("rig: the project has no current rig (run facesynth rig)")
        shapes = []
        for name, delta in rig.arkit_deltas().items():
            ids = np.flatnonzero(np.abs(delta).max(axis=1) > RIG_DELTA_FLOOR_CM)
            shapes.append({"name": name, "ids": b64(ids, np.uint32), "deltas": b64(delta[ids])})
        assert [s["name"] for s in shapes] == list(ARKIT_NAMES)
        return {"names": list(ARKIT_NAMES), "n_vertices": rig.n_vertices, "shapes": shapes}

    @router.post("/api/export")
    async def start_export(request: Request) -> Response:
        """``{"kind": "video", "size": 512, "fps": 24}`` (the saved timeline as MP4) or
        ``{"kind": "glb"}`` (morph targets, with the timeline as an animation when there is one)."""
        doc = await json_body(request, "export", empty={})
        kind = doc.get("kind") if isinstance(doc, dict) else None
        if not isinstance(kind, str) or kind not in EXPORT_FILES:
            raise InputError(f"export.kind: expected one of {list(EXPORT_FILES)}")
        size = doc.get("size", 512)
        if not isinstance(size, int) or isinstance(size, bool) or not 64 <= size <= 2048:
            raise InputError("export.size: expected 64..2048 pixels")
        scene.subject()  # a clear 400 now when there is nothing to export
        if kind == "video" and not files.timeline.is_file():
            raise InputError("export: a video needs a timeline (add keyframes first)")
        job = jobs.start_task(kind, lambda job: _export(root, kind, size, job))
        if job is None:
            return JSONResponse({"error": "a job is already running"}, status_code=409)
        return JSONResponse({"job": job.id}, status_code=202)

    @router.get("/api/exports/{name}")
    def get_export(name: str) -> Response:
        if name not in EXPORT_FILES.values():
            return JSONResponse({"error": f"no export {name!r}"}, status_code=404)
        path = files.exports / name
        if not path.is_file():
            return JSONResponse({"error": f"{name} has not been exported yet"}, status_code=404)
        return FileResponse(path, filename=name)

    return router


def _export(root: Path, kind: str, size: int, job: Job) -> dict[str, object]:
    """Write ``PROJECT/exports/<file>`` through the library (atomically, as its writers do)."""
    from facesynth.animation import load_timeline
    from facesynth.animation.render import render_frames, write_animation
    from facesynth.export import timeline_weights, write_glb
    from facesynth.expression.io import load_subject
    from facesynth.template import load_template

    files = ProjectFiles(root)
    subject = load_subject(files.subject)
    template = load_template()
    out = files.exports / EXPORT_FILES[kind]
    out.parent.mkdir(parents=True, exist_ok=True)
    timeline_path = files.timeline
    timeline = load_timeline(timeline_path) if timeline_path.is_file() else None
    rig = None
    if timeline is not None and timeline.tracks.get("rig"):
        # A take plays on the person's rig: the current one (made from this neutral) only.
        from facesynth.errors import StaleRigError
        from facesynth.rig.io import load_current_rig

        try:
            rig = load_current_rig(files.rig, subject.expressions[subject.neutral].vertices)
        except StaleRigError:
            rig = None
        if rig is None:
            raise InputError(
                "export: the timeline is a take; it needs the project's current rig (run facesynth rig)"
            )
    if kind == "glb":
        animation = timeline_weights(timeline, subject) if timeline is not None else None
        extra = rig.arkit_deltas() if rig is not None else None
        summary = write_glb(out, subject, template, weights_over_time=animation, extra_targets=extra)
        job.lines.append(
            f"wrote {out.name}: {summary.vertices} vertices, targets {', '.join(summary.targets)}"
        )
    else:
        if timeline is None:
            raise InputError("export: a video needs a timeline (add keyframes first)")
        total = len(timeline.frame_times())
        done = [0]

        def tick() -> None:
            done[0] += 1
            if done[0] % 10 == 0 or done[0] == total:
                job.lines.append(f"frame {done[0]}/{total}")

        write_animation(
            out, render_frames(timeline, subject, template, size=size, rig=rig), timeline.fps, tick
        )
        job.lines.append(f"wrote {out.name}: {total} frames at {size} px")
    return {"file": out.name, "url": f"/api/exports/{out.name}", "bytes": out.stat().st_size}
