"""facesynth studio: the local web application's server side (issue 7; API first, front end to come)."""

from facesynth.studio.app import MAX_UPLOAD_BYTES, create_app
from facesynth.studio.jobs import Job, JobRunner

__all__ = ["MAX_UPLOAD_BYTES", "Job", "JobRunner", "create_app"]
