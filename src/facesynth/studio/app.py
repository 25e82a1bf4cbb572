"""The studio's JSON API over one project (FastAPI; issue 7, the paper's interactive tool, §5).

Every route works through the library (``facesynth.project``, ``facesynth.annotations``); the
browser only renders. Edits are saved at once and atomically (no "save" button to forget) and can
be undone and redone. Long stages (the build) run in a background thread; clients poll
``/api/jobs/ID`` or follow ``/api/jobs/ID/events`` (server-sent events).

Safety: :mod:`facesynth.studio.trust` (loopback clients and Host names unless the app is created
with ``allow_remote=True``, the studio's own page only, a token on every request); every name in a
URL must be a plain project name (no ``/``, no ``..``), so no path leaves the project folder;
uploads are limited to :data:`MAX_UPLOAD_BYTES` and must decode as images; malformed JSON and
invalid annotations get a 4xx with a message, and nothing is written then.
"""

from __future__ import annotations

import asyncio
import errno
import json
import os
import tempfile
import threading
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request, UploadFile
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse, JSONResponse, Response, StreamingResponse
from fastapi.staticfiles import StaticFiles

from facesynth.annotations import Annotations
from facesynth.errors import FacesynthError, InputError, NotFoundError, ProjectError
from facesynth.expression.io import has_subject
from facesynth.fileio import atomic_write_bytes, atomic_write_json
from facesynth.images import PHOTO_SUFFIXES
from facesynth.oserrors import describe_os_error
from facesynth.project import STAGES, add_photos, load_project
from facesynth.project.layout import ExpressionFolder, ProjectFiles
from facesynth.project.model import check_name
from facesynth.studio.history import EditHistory
from facesynth.studio.jobs import JobRunner
from facesynth.studio.limits import BodyLimit
from facesynth.studio.routes import DESIGN_KEY, studio_router
from facesynth.studio.trust import new_token, trust_middleware
from facesynth.studio.versions import version_of

__all__ = ["MAX_UPLOAD_BYTES", "create_app"]

MAX_UPLOAD_BYTES = 40 * 1024 * 1024  # a 100 MP JPEG is about 30 MB
MAX_JSON_BYTES = 8 * 1024 * 1024
TIMELINE_KEY = ":timeline"  # not a valid expression name, so it cannot collide with one
STATIC = Path(__file__).parent / "static"  # the built front end (scripts/setup.sh: npm run build)


def _error(status: int, message: str) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status)


class _BodyError(Exception):
    """A request body the API cannot read: answered with ``status`` and ``message``."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


async def _json_body(request: Request, what: str, *, empty: object = None) -> Any:
    """The request's JSON document (``empty`` for a blank body when given), or a 413 / 415 / 400.

    The body must say it is JSON: a ``text/plain`` or form body is what another site's page
    can send without asking first."""
    body = await request.body()
    kind = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if body.strip() and kind != "application/json":
        raise _BodyError(415, f"{what}: expected Content-Type: application/json, got {kind or 'none'!r}")
    if len(body) > MAX_JSON_BYTES:
        raise _BodyError(413, f"{what}: larger than {MAX_JSON_BYTES // (1024 * 1024)} MB")
    if empty is not None and not body.strip():
        return empty
    try:
        return json.loads(body)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise _BodyError(400, f"{what}: not valid JSON ({exc})") from None
    except RecursionError:
        raise _BodyError(400, f"{what}: nested too deeply to be a facesynth document") from None


def _body_limit(method: str, path: str) -> tuple[int, str]:
    """(bytes, what) a request body may be: a photograph's upload, or any other (JSON) body."""
    if method == "POST" and path.startswith("/api/expressions/") and path.endswith("/photos"):
        return MAX_UPLOAD_BYTES, "photo"
    return MAX_JSON_BYTES, "request"


def _without_paths(message: str, root: Path) -> str:
    """``message`` with the project's folder and the server's temporary folder left out of every
    path in it: a page is told which file, never where the disk keeps it."""
    for folder, name in ((root.resolve(), "<project>"), (root.absolute(), "<project>")):
        message = message.replace(str(folder), name)
    return message.replace(str(Path(tempfile.gettempdir()).resolve()), "<upload>").replace(
        tempfile.gettempdir(), "<upload>"
    )


def _check_image_paths(ann: Annotations, root: Path) -> None:
    """Every image file the annotations name must lie inside the project: the studio reads and
    serves what they name, so a document from the browser must not reach other files. The
    message names no path on the disk (it would tell a page what exists)."""
    inside = root.resolve()
    for view in ann.images:
        path = ann.image_path(view)
        if path is None:
            continue
        if inside not in path.resolve().parents:
            raise InputError(
                f"annotations: images.{view}.path must name a photograph inside the project "
                "(as the build writes it, relative to the expression's folder)"
            )


def _render_blend(root: Path, weights: dict[str, Any], size: int, azimuth: Any, elevation: Any) -> bytes:
    """PNG bytes of a global blend of ``root``'s subject (§4)."""
    import io as _io

    import numpy as np
    from PIL import Image

    from facesynth.animation import default_camera
    from facesynth.expression import render_blend, weight_column
    from facesynth.expression.io import load_subject
    from facesynth.render import TexturedMesh
    from facesynth.template import load_template

    files = ProjectFiles(root)
    if not has_subject(files.subject):
        raise ProjectError("the project has no subject yet (build its neutral first)")
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in weights.values()):
        raise InputError("blend: weights must be numbers")
    if not all(isinstance(v, (int, float)) for v in (azimuth, elevation)):
        raise InputError("blend: azimuth_deg and elevation_deg must be numbers")
    subject = load_subject(files.subject)
    unknown = sorted(set(weights) - set(subject.names))
    if unknown:
        raise InputError(f"blend: unknown expression(s) {unknown} (the subject has {subject.names})")
    template = load_template()
    camera = default_camera(subject, size, float(azimuth), float(elevation))
    image = render_blend(
        camera,
        subject,
        weight_column(subject, {k: float(v) for k, v in weights.items()}),
        TexturedMesh.from_template(template),
        rigid_groups=dict(template.rigid_groups),
    )
    buf = _io.BytesIO()
    Image.fromarray(np.clip(np.round(image * 255), 0, 255).astype(np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


def create_app(
    project_root: str | os.PathLike[str], *, allow_remote: bool = False, token: str | None = None
) -> FastAPI:
    """The studio's API for the project at ``project_root`` (which must exist).

    ``token``: what every request must carry (:mod:`facesynth.studio.trust`; default: a new
    random one); it is ``app.state.token``, for the address to print.
    """
    root = Path(project_root)
    load_project(root)  # fail now, with the project's own message, if it is not one
    if token is not None and len(token) < 16:
        raise InputError("token: expected at least 16 characters")
    app = FastAPI(title="facesynth studio", docs_url=None, redoc_url=None)
    app.state.token = new_token() if token is None else token
    history = EditHistory()
    jobs = JobRunner(root)
    app.state.jobs = jobs

    app.middleware("http")(trust_middleware(app.state.token, allow_remote=allow_remote))
    app.add_middleware(BodyLimit, limit_for=_body_limit)

    @app.exception_handler(_BodyError)
    async def body_error(request: Request, exc: _BodyError) -> JSONResponse:
        return _error(exc.status, str(exc))

    # One edit at a time: a save or an undo reads the file, steps the history and writes the file
    # as one step (ten concurrent undos used to restore the wrong versions and lose some).
    edits = threading.Lock()

    def save_edit(
        path: Path, key: str, document: dict[str, Any], if_match: str | None = None
    ) -> JSONResponse:
        """Write ``document`` atomically, remembering the previous file for undo. With
        ``if_match`` (the request's ``If-Match``), only over that version of the file: an edit
        made from a version since replaced gets a 409 and changes nothing."""
        with edits:
            before = path.read_bytes() if path.is_file() else None
            if if_match is not None and if_match.strip() not in ("*", version_of(before)):
                return JSONResponse(
                    {"error": f"{path.name} changed since this version was read: reload, then edit"},
                    status_code=409,
                    headers={"ETag": version_of(before)},
                )
            atomic_write_json(path, document)
            history.record(key, before)
            undo, redo = history.depth(key)
            after = path.read_bytes()
        return JSONResponse({"saved": True, "undo": undo, "redo": redo}, headers={"ETag": version_of(after)})

    @app.exception_handler(OSError)
    async def os_error(request: Request, exc: OSError) -> JSONResponse:
        # Disk full: 507 Insufficient Storage; anything else the system refused: 500, in one line.
        status = 507 if exc.errno in (errno.ENOSPC, errno.EDQUOT) else 500
        return _error(status, _without_paths(describe_os_error(exc), root))

    @app.exception_handler(FacesynthError)
    async def facesynth_error(request: Request, exc: FacesynthError) -> JSONResponse:
        return _error(404 if isinstance(exc, NotFoundError) else 400, _without_paths(str(exc), root))

    files = ProjectFiles(root)

    def expr_folder(name: str) -> ExpressionFolder:
        project = load_project(root)
        project.require(check_name(name, "expression"))
        return project.folder(name)

    @app.get("/api/project")
    def get_project() -> dict[str, Any]:
        project = load_project(root)
        doc = project.to_json()
        doc["built"] = {name: sorted(project.folder(name).state().stages) for name in project.expressions}
        doc["subject_ready"] = has_subject(files.subject)
        return doc

    @app.get("/api/expressions/{expression}/photos/{view}")
    def get_photo(expression: str, view: str) -> Response:
        project = load_project(root)
        entry = project.require(check_name(expression, "expression"))
        check_name(view, "view")
        if view not in entry.photos:
            return _error(404, f"expression {expression!r} has no view {view!r}")
        path = project.photo_path(entry.photos[view]).resolve()
        if root.resolve() not in path.parents:
            return _error(400, "photo path leaves the project")  # a hand-edited project.json
        return FileResponse(path)

    @app.get("/api/expressions/{expression}/annotations")
    def get_annotations(expression: str) -> Response:
        path = expr_folder(expression).annotations
        if not path.is_file():
            return _error(404, f"expression {expression!r} has no annotations yet")
        data = path.read_bytes()
        return Response(data, media_type="application/json", headers={"ETag": version_of(data)})

    @app.get("/api/expressions/{expression}/thumbnail")
    def get_thumbnail(expression: str, size: int = 256) -> Response:
        from facesynth.project.thumbnail import expression_thumbnail

        check_name(expression, "expression")
        path = expression_thumbnail(root, expression, size=size)  # not built yet: NotFoundError, 404
        return FileResponse(path, media_type="image/png")

    @app.put("/api/expressions/{expression}/annotations")
    async def put_annotations(expression: str, request: Request) -> Response:
        folder = expr_folder(expression)
        doc = await _json_body(request, "annotations")
        ann = Annotations.from_json(doc, where="annotations", base_dir=folder.root)  # raises a 400 if bad
        if ann.expression != expression:
            raise InputError(f"annotations: 'expression' is {ann.expression!r}, the URL says {expression!r}")
        _check_image_paths(ann, root)
        # The save takes the edit lock and fsyncs: in the thread pool, not on the event loop.
        return await run_in_threadpool(
            save_edit, folder.annotations, expression, ann.to_json(), request.headers.get("if-match")
        )

    def _restore(expression: str, which: str) -> Response:
        if expression == TIMELINE_KEY:
            path = files.timeline
        elif expression == DESIGN_KEY:
            path = files.design
        else:
            path = expr_folder(expression).annotations
        with edits:
            current = path.read_bytes() if path.is_file() else None
            ok, contents = (history.undo if which == "undo" else history.redo)(expression, current)
            if not ok:
                return _error(409, f"nothing to {which} for {expression!r}")
            if contents is None:
                path.unlink(missing_ok=True)
            else:
                atomic_write_bytes(path, contents)
            undo, redo = history.depth(expression)
        return JSONResponse({which: True, "undo": undo, "redo": redo}, headers={"ETag": version_of(contents)})

    def history_routes(which: str) -> None:
        """POST .../undo and .../redo for the annotations, the timeline and the design."""

        def annotations(expression: str) -> Response:
            return _restore(expression, which)

        def timeline() -> Response:
            return _restore(TIMELINE_KEY, which)

        def design() -> Response:
            return _restore(DESIGN_KEY, which)

        app.post(f"/api/expressions/{{expression}}/annotations/{which}")(annotations)
        app.post(f"/api/timeline/{which}")(timeline)
        app.post(f"/api/design/{which}")(design)

    for which in ("undo", "redo"):
        history_routes(which)

    @app.post("/api/expressions/{expression}/photos")
    async def upload_photo(expression: str, file: UploadFile) -> Response:
        check_name(expression, "expression")
        name = Path(file.filename or "").name
        stem, suffix = Path(name).stem, Path(name).suffix.lower()
        check_name(stem, "photo name")
        if suffix not in PHOTO_SUFFIXES:
            return _error(400, f"photo: {name!r} is not a photograph ({', '.join(PHOTO_SUFFIXES)})")
        with tempfile.TemporaryDirectory() as tmp:
            dest = Path(tmp) / f"{stem}{suffix}"
            size = 0
            with open(dest, "wb") as fh:
                while chunk := await file.read(1 << 20):
                    size += len(chunk)
                    if size > MAX_UPLOAD_BYTES:
                        return _error(413, f"photo: larger than {MAX_UPLOAD_BYTES // (1024 * 1024)} MB")
                    fh.write(chunk)
            # Decoding a large photograph takes seconds: not on the event loop, which serves the
            # other requests meanwhile. add_photos decodes it whole (a truncated file is refused
            # before the project changes).
            project = await run_in_threadpool(add_photos, root, expression, [dest])
        return JSONResponse({"views": list(project.expressions[expression].photos)})

    @app.get("/api/timeline")
    def get_timeline() -> Response:
        path = files.timeline
        if not path.is_file():
            return _error(404, "the project has no timeline yet")
        data = path.read_bytes()
        return Response(data, media_type="application/json", headers={"ETag": version_of(data)})

    @app.put("/api/timeline")
    async def put_timeline(request: Request) -> Response:
        from facesynth.animation.timeline import Timeline

        doc = await _json_body(request, "timeline")
        timeline = Timeline.from_json(doc, where="timeline")  # a 400 naming the field if bad
        return await run_in_threadpool(
            save_edit, files.timeline, TIMELINE_KEY, timeline.to_json(), request.headers.get("if-match")
        )

    @app.post("/api/render/blend")
    async def render_blend_image(request: Request) -> Response:
        """PNG of a global blend of the built subject: ``{"weights": {"smile": 0.5, ...},
        "size": 256, "azimuth_deg": 15, "elevation_deg": 5}`` (the neutral takes the rest)."""
        doc = await _json_body(request, "blend", empty={})
        if not isinstance(doc, dict) or not isinstance(doc.get("weights", {}), dict):
            return _error(400, "blend: expected {'weights': {expression: weight}}")
        size = doc.get("size", 256)
        if not isinstance(size, int) or not 32 <= size <= 1024:
            return _error(400, "blend: 'size' must be 32..1024 pixels")
        png = _render_blend(
            root, doc.get("weights", {}), size, doc.get("azimuth_deg", 15.0), doc.get("elevation_deg", 5.0)
        )
        return Response(png, media_type="image/png")

    @app.post("/api/build")
    async def start_build(request: Request) -> Response:
        doc = await _json_body(request, "build", empty={})
        only = doc.get("only", []) if isinstance(doc, dict) else None
        if not isinstance(only, list) or not all(isinstance(n, str) for n in only):
            return _error(400, "build: 'only' must be a list of expression names")
        until = doc.get("until", STAGES[-1])
        if until not in STAGES:
            return _error(400, f"build: 'until' must be one of {list(STAGES)}")
        project = load_project(root)
        for n in only:
            project.require(check_name(n, "expression"))
        job = jobs.start(only, until)
        if job is None:
            return _error(409, "a job is already running")
        return JSONResponse({"job": job.id}, status_code=202)

    @app.get("/api/jobs/{job_id}")
    def get_job(job_id: str, since: int = 0) -> Response:
        job = jobs.jobs.get(job_id)
        if job is None:
            return _error(404, f"no job {job_id!r}")
        return JSONResponse(job.to_json(max(0, since)))

    @app.get("/api/jobs/{job_id}/events")
    async def job_events(job_id: str) -> Response:
        job = jobs.jobs.get(job_id)
        if job is None:
            return _error(404, f"no job {job_id!r}")

        async def stream() -> AsyncIterator[str]:
            sent = 0
            while True:
                lines = job.lines[sent:]
                for line in lines:
                    yield f"data: {json.dumps({'line': line})}\n\n"
                sent += len(lines)
                if job.status != "running" and sent >= len(job.lines):
                    yield f"event: end\ndata: {json.dumps(job.to_json(len(job.lines)))}\n\n"
                    return
                await asyncio.sleep(0.2)

        return StreamingResponse(stream(), media_type="text/event-stream")

    app.include_router(studio_router(root, jobs, _json_body, save_edit))

    @app.get("/")
    def index() -> Response:
        page = STATIC / "index.html"
        if not page.is_file():
            return Response(
                "<h1>facesynth studio</h1><p>The front end is not built: run"
                " <code>bash scripts/setup.sh</code> (it runs <code>npm ci</code> and"
                " <code>npm run build</code> in <code>src/facesynth/studio/web</code>)."
                " The API is at <a href='/api/project'>/api/project</a>.</p>",
                media_type="text/html",
            )
        return FileResponse(page, media_type="text/html")

    if (STATIC / "assets").is_dir():
        app.mount("/assets", StaticFiles(directory=STATIC / "assets"), name="assets")

    return app
