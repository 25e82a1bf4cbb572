"""facesynth studio: the local web application (issue 7, §5): its JSON API over a project, and the
built front end (``web/``: TypeScript + three.js, built into ``static/`` by scripts/setup.sh)."""

from facesynth.studio.app import MAX_UPLOAD_BYTES, create_app
from facesynth.studio.jobs import Job, JobRunner

__all__ = ["MAX_UPLOAD_BYTES", "Job", "JobRunner", "create_app"]
