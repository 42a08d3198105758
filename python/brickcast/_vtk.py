"""VTK and PyVista interop: ``vtkImageData`` / ``pyvista.ImageData`` <-> :class:`Volume`.

Behind ``Volume.from_vtk`` and ``Volume.to_pyvista``. Neither package is a
dependency: ``from_vtk`` duck-types its argument (a ``pyvista.ImageData`` is
a ``vtkImageData``) and imports VTK's numpy bridge only when called;
``to_pyvista`` imports pyvista when called.

Conventions, as brickcast's ``.vti`` reader:

* VTK point data are x-fastest, so the flat array reshaped to ``(nz, ny, nx)``
  is brickcast's ``[z, y, x]`` with no copy (brickcast copies it once).
* Point ``(i, j, k)`` of the extent is at ``origin + direction @ (spacing *
  (i, j, k))``; voxel 0 of the Volume is the extent's first point, so an
  extent that does not start at 0 moves the origin there. A negative
  spacing flips that axis's direction instead.
* VTK has no patient convention: its world coordinates are taken as they
  are, as LPS millimetres (as ITK and brickcast's MetaImage and ``.vti``
  loaders do), so nothing is flipped either way.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def _direction(image: Any) -> np.ndarray:
    get = getattr(image, "GetDirectionMatrix", None)  # VTK >= 9
    if get is None:
        return np.eye(3)
    m = get()
    return np.array([[m.GetElement(r, c) for c in range(3)] for r in range(3)], dtype=np.float64)


def _scalars(image: Any) -> Any:
    """The active point scalars, else the first one-component point array."""
    pd = image.GetPointData()
    arr = pd.GetScalars()
    if arr is None:
        for i in range(pd.GetNumberOfArrays()):
            a = pd.GetArray(i)
            if a is not None and a.GetNumberOfComponents() == 1:
                return a
        cells = image.GetCellData().GetNumberOfArrays() if hasattr(image, "GetCellData") else 0
        what = "only cell data (a value per cell)" if cells else "no one-component point-data array"
        raise ValueError(f"the image has {what}; brickcast reads scalar point data")
    if arr.GetNumberOfComponents() != 1:
        raise ValueError(
            f"the active scalars '{arr.GetName()}' have {arr.GetNumberOfComponents()} components; "
            "brickcast reads scalar volumes"
        )
    return arr


def from_vtk(image: Any, **kwargs: Any) -> Any:
    """A :class:`Volume` from a 3D ``vtkImageData`` or ``pyvista.ImageData``, keeping its geometry."""
    from . import Volume

    needed = ("GetExtent", "GetSpacing", "GetOrigin", "GetPointData")
    if not all(hasattr(image, m) for m in needed):
        raise TypeError(f"expected a vtkImageData or pyvista.ImageData, got {type(image).__name__}")
    from vtkmodules.util.numpy_support import vtk_to_numpy

    x0, x1, y0, y1, z0, z1 = image.GetExtent()
    nx, ny, nz = x1 - x0 + 1, y1 - y0 + 1, z1 - z0 + 1
    values = vtk_to_numpy(_scalars(image))
    if values.size != nx * ny * nz or min(nx, ny, nz) < 1:
        raise ValueError(f"the scalars hold {values.size} values, the extent {image.GetExtent()} needs {nx * ny * nz}")
    spacing = np.array(image.GetSpacing(), dtype=np.float64)
    direction = _direction(image)
    start = spacing * np.array([x0, y0, z0], dtype=np.float64)
    origin = np.array(image.GetOrigin(), dtype=np.float64) + direction @ start
    flip = np.where(spacing < 0, -1.0, 1.0)
    return Volume(
        values.reshape(nz, ny, nx),
        spacing=np.abs(spacing),
        origin=origin,
        direction=direction * flip,
        **kwargs,
    )


def to_pyvista(volume: Any, name: str = "values") -> Any:
    """A ``pyvista.ImageData`` holding ``volume.array`` as point data ``name``, with its geometry."""
    try:
        import pyvista as pv
    except ImportError as e:
        raise ImportError("Volume.to_pyvista() needs pyvista: pip install pyvista") from e
    grid = pv.ImageData(
        dimensions=volume.dims,
        spacing=volume.spacing,
        origin=volume.origin,
        direction_matrix=np.asarray(volume.direction),
    )
    grid.point_data[name] = volume.array.reshape(-1)  # [z, y, x] C order is x-fastest
    grid.point_data.active_scalars_name = name
    return grid
