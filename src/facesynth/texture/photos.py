"""The photographs a texture is taken from (§3): each annotated image's file with its camera.

``facesynth texture``, ``facesynth render --view-dependent`` and the build's texture stage (and
the hold-out check and view textures after it) all load them here, with the same checks: every
image has a file, a camera, and the size the annotations say (the marks and the camera were made
for that size, so a replaced or rescaled photograph would be textured in the wrong place).
"""

from __future__ import annotations

from collections.abc import Mapping

from facesynth.annotations import Annotations
from facesynth.camera import Camera
from facesynth.camera_file import CameraSet
from facesynth.errors import InputError
from facesynth.images import Photo, load_image

__all__ = ["load_photos"]


def load_photos(
    annotations: Annotations,
    cameras: CameraSet | Mapping[str, Camera],
    *,
    where: str = "annotations",
    cameras_where: str = "cameras",
    error: type[InputError] = InputError,
) -> list[Photo]:
    """The photographs ``annotations`` lists, in its order, each with its camera from ``cameras``.

    Args:
        annotations: the images (file paths relative to its folder, and sizes).
        cameras: image name -> camera (or a camera set, e.g. from ``cameras.json``).
        where: what the annotations are called in messages (e.g. their file's path).
        cameras_where: what the cameras are called in messages.
        error: the error type raised (e.g. :class:`~facesynth.errors.ProjectError` in a project).

    Raises:
        InputError: (or ``error``) an image has no file path or no camera, or its file's size
            differs from the annotations'; the message names the image and the file. An unreadable
            file raises :class:`InputError` from :func:`facesynth.images.load_image`. (Annotations
            always list at least one image, so the result is never empty.)
    """
    by_name = cameras.cameras if isinstance(cameras, CameraSet) else cameras
    photos = []
    for name, info in annotations.images.items():
        path = annotations.image_path(name)
        if path is None:
            raise error(f"{where}: image {name!r} has no file path")
        if name not in by_name:
            raise error(f"{cameras_where}: no camera for image {name!r}")
        image = load_image(path)
        if image.shape[:2] != (info.height, info.width):
            raise error(
                f"image {name!r}: {path.name} is {image.shape[1]}x{image.shape[0]} but the annotations "
                f"say {info.width}x{info.height}"
            )
        photos.append(Photo(name=name, camera=by_name[name], image=image))
    return photos
