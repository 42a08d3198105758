"""brickcast: fast CPU direct volume rendering of CT and MR volumes, from numpy.

Quick start::

    import numpy as np, brickcast
    ct = brickcast.Volume(hu_array_zyx, spacing=(0.7, 0.7, 1.25))   # int16 HU, indexed [z, y, x]
    rgba = brickcast.render(ct, "bone", brickcast.Camera(azimuth=30), size=(512, 512))
    rgba.shape, rgba.dtype                                          # (512, 512, 4) uint8

Conventions (the same as the ``brickcast`` command line, ITK and DICOM):

* Arrays are indexed ``[z, y, x]`` whatever their memory order, as
  SimpleITK's ``GetArrayFromImage`` and a ``np.stack`` of DICOM slices give
  them; nibabel arrays are ``[x, y, z]``: use :func:`from_nibabel` or pass
  ``array.T``.
* ``spacing``, ``origin`` and ``dims`` are in (x, y, z) order, in patient LPS
  millimetres; ``direction`` is a 3x3 matrix whose column c is the world
  direction of axis c (SimpleITK's ``GetDirection()`` in row-major order).
* Images come back as ``(height, width, 4)`` numpy arrays, row 0 at the top;
  ``size`` is ``(width, height)`` as the CLI's ``--size WxH``.

The classes are implemented in Rust (``brickcast._native``); this module adds
the module-level :func:`render` and the interop helpers.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any, Optional

from ._native import (
    Camera,
    Labels,
    Renderer,
    TransferFunction,
    Volume,
    __version__,
    encode_png,
    load,
    load_labels,
    phantom,
)
from ._native import presets_dict as _presets_dict

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

__all__ = [
    "Camera",
    "Labels",
    "Renderer",
    "TransferFunction",
    "Volume",
    "__version__",
    "encode_png",
    "from_nibabel",
    "from_simpleitk",
    "load",
    "load_labels",
    "phantom",
    "presets",
    "render",
    "save_png",
]

_default_renderer: Optional[Renderer] = None
_default_lock = threading.Lock()


def presets() -> dict:
    """``{name: description}`` of the transfer-function presets, in the CLI's order."""
    return dict(_presets_dict())


def default_renderer() -> Renderer:
    """The shared :class:`Renderer` behind :func:`render` (made on first use, all cores).

    It keeps the bricked copy of the last volume rendered; ``default_renderer().clear()`` frees it.
    """
    global _default_renderer
    with _default_lock:
        if _default_renderer is None:
            _default_renderer = Renderer()
        return _default_renderer


def render(volume: Volume, tf: Any = None, camera: Optional[Camera] = None, **kwargs: Any) -> "np.ndarray":
    """Renders ``volume`` with the shared default renderer; see :meth:`Renderer.render`.

    Rendering the same :class:`Volume` object again reuses its bricks.
    """
    return default_renderer().render(volume, tf, camera, **kwargs)


def save_png(path: Any, image: "np.ndarray") -> None:
    """Writes an 8-bit ``(height, width, 3 or 4)`` image as PNG (RGB or RGBA).

    The file is written under a temporary name in the same folder and renamed,
    so a reader (or a crash) never sees half a PNG.
    """
    import os
    import secrets

    data = encode_png(image)
    path = os.fsdecode(path)
    # A fresh name per call, created exclusively (mode 0666 less the umask, as
    # open() would): threads writing one path never share a temporary file.
    tmp = f"{path}.{secrets.token_hex(8)}.tmp"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def from_simpleitk(image: Any, **kwargs: Any) -> Volume:
    """A :class:`Volume` from a 3D ``SimpleITK.Image``, keeping its geometry.

    SimpleITK's physical space is LPS, as brickcast's, so spacing, origin and
    direction carry over unchanged. The pixels are read through
    ``GetArrayViewFromImage`` (no copy), so the only copy is brickcast's own.
    Extra keyword arguments go to :class:`Volume` (e.g. ``modality="CT"``).
    """
    import SimpleITK as sitk

    if image.GetDimension() != 3:
        raise ValueError(f"expected a 3D SimpleITK image, got {image.GetDimension()}D")
    if image.GetNumberOfComponentsPerPixel() != 1:
        raise ValueError("expected a scalar image (one component per pixel)")
    array = sitk.GetArrayViewFromImage(image)  # [z, y, x]
    return Volume(
        array,
        spacing=image.GetSpacing(),
        origin=image.GetOrigin(),
        direction=image.GetDirection(),
        **kwargs,
    )


def from_nibabel(img: Any, frame: Optional[int] = None, **kwargs: Any) -> Volume:
    """A :class:`Volume` from a nibabel image (NIfTI, ...), keeping its geometry.

    nibabel's affine maps ``(i, j, k)`` to RAS millimetres; brickcast works in
    LPS, so x and y are negated (as ITK and brickcast's own NIfTI loader do).
    Scaled data (``scl_slope``/``scl_inter``) arrive as nibabel scales them.
    ``frame`` picks one volume of a 4D image. Extra keyword arguments go to
    :class:`Volume`.
    """
    import numpy as np

    data = np.asanyarray(img.dataobj)  # [i, j, k], usually Fortran order
    if data.ndim == 4:
        if frame is None:
            raise ValueError(f"4D image with {data.shape[3]} volumes: pass frame=")
        data = data[..., frame]
    elif frame is not None:
        raise ValueError("frame= is only for 4D images")
    while data.ndim > 3 and data.shape[-1] == 1:
        data = data[..., 0]
    if data.ndim != 3:
        raise ValueError(f"expected a 3D image, got shape {data.shape}")
    affine = np.asarray(img.affine, dtype=np.float64)
    lps = np.diag([-1.0, -1.0, 1.0]) @ affine[:3, :4]
    linear, origin = lps[:, :3], lps[:, 3]
    spacing = np.linalg.norm(linear, axis=0)
    direction = linear / spacing
    return Volume(data.T, spacing=spacing, origin=origin, direction=direction, **kwargs)
