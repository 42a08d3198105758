"""VTK and PyVista: .vti files written by VTK itself in every mode, brickcast's .vti read by VTK,
Volume.from_vtk / Volume.to_pyvista (each skips when its package is missing)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import brickcast
from _helpers import run_cli

SPACING = (0.8, 0.9, 1.5)
ORIGIN = (-20.0, -25.5, 30.25)
EXTENT = (2, 29, -3, 20, 5, 24)  # 28 x 24 x 20 points, not starting at 0
_c, _s = np.cos(np.radians(20)), np.sin(np.radians(20))
DIRECTION = np.array([[_c, -_s, 0.0], [_s, _c, 0.0], [0.0, 0.0, -1.0]])
DIMS = tuple(EXTENT[2 * a + 1] - EXTENT[2 * a] + 1 for a in range(3))


def hu_zyx(dtype=np.int16) -> np.ndarray:
    nx, ny, nz = DIMS
    z, y, x = np.meshgrid(*[np.linspace(-1, 1, n) for n in (nz, ny, nx)], indexing="ij")
    hu = np.where(x**2 + y**2 + z**2 < 0.7, 600, -1000).astype(np.float64)
    hu[(x > 0.4) & (np.abs(y) < 0.3) & (z > 0.2)] = 1500  # asymmetric: axis mix-ups show
    hu += np.arange(hu.size).reshape(hu.shape) % 7
    if np.issubdtype(dtype, np.floating):
        hu = hu + 0.25
    elif np.issubdtype(dtype, np.unsignedinteger):
        hu = hu + 1000
    return hu.astype(dtype)


def vtk_image(vtk, array_zyx: np.ndarray):
    from vtkmodules.util.numpy_support import numpy_to_vtk

    img = vtk.vtkImageData()
    img.SetExtent(*EXTENT)
    img.SetSpacing(*SPACING)
    img.SetOrigin(*ORIGIN)
    img.SetDirectionMatrix(*DIRECTION.ravel())
    arr = numpy_to_vtk(array_zyx.ravel(), deep=1)  # [z, y, x] C order = x fastest
    arr.SetName("density")
    img.GetPointData().SetScalars(arr)
    return img


def assert_geometry_is_vtks(v: brickcast.Volume, img) -> None:
    """brickcast's voxel (i, j, k) is VTK's point (x0 + i, y0 + j, z0 + k), at the same place."""
    x0, y0, z0 = EXTENT[0], EXTENT[2], EXTENT[4]
    assert v.dims == DIMS
    for ijk in [(0, 0, 0), (DIMS[0] - 1, 0, 0), (3, 17, 11), (DIMS[0] - 1, DIMS[1] - 1, DIMS[2] - 1)]:
        p = [0.0, 0.0, 0.0]
        img.TransformIndexToPhysicalPoint(ijk[0] + x0, ijk[1] + y0, ijk[2] + z0, p)
        np.testing.assert_allclose(v.affine @ np.array([*ijk, 1.0]), [*p, 1.0], atol=1e-9)
    assert v.spacing == pytest.approx(SPACING)
    np.testing.assert_allclose(v.direction, DIRECTION, atol=1e-15)


MODES = [
    # (data mode, encode appended data, compressor, header type, byte order)
    ("ascii", False, None, 64, "little"),
    ("binary", False, "zlib", 64, "little"),
    ("binary", False, None, 32, "big"),
    ("binary", False, "zlib", 32, "big"),
    ("appended", False, "zlib", 64, "little"),
    ("appended", False, None, 32, "little"),
    ("appended", False, None, 64, "big"),
    ("appended", True, "zlib", 32, "little"),
    ("appended", True, None, 64, "big"),
]


def write_with_vtk(vtk, img, path, mode, encode, compressor, header, order) -> None:
    w = vtk.vtkXMLImageDataWriter()
    w.SetFileName(str(path))
    w.SetInputData(img)
    {"ascii": w.SetDataModeToAscii, "binary": w.SetDataModeToBinary, "appended": w.SetDataModeToAppended}[mode]()
    w.SetEncodeAppendedData(encode)
    w.SetCompressorTypeToZLib() if compressor else w.SetCompressorTypeToNone()
    w.SetHeaderTypeToUInt64() if header == 64 else w.SetHeaderTypeToUInt32()
    w.SetByteOrderToBigEndian() if order == "big" else w.SetByteOrderToLittleEndian()
    assert w.Write() == 1


@pytest.mark.parametrize("mode", MODES, ids=lambda m: "-".join(str(x) for x in m))
@pytest.mark.parametrize("dtype", [np.int16, np.uint8, np.float32, np.int32], ids=lambda d: np.dtype(d).name)
def test_vtk_writes_brickcast_reads(tmp_path, mode, dtype):
    vtk = pytest.importorskip("vtk")
    data = hu_zyx(dtype) if dtype != np.uint8 else (hu_zyx(np.int16) % 251).astype(np.uint8)
    img = vtk_image(vtk, data)
    path = tmp_path / "vtk.vti"
    write_with_vtk(vtk, img, path, *mode)
    v = brickcast.load(path)
    assert v.info()["format"] == "vti"
    assert v.dtype == np.dtype(dtype).name
    if dtype == np.float32:
        # Real values are quantized to 16 bits: within half a step.
        step = (float(data.max()) - float(data.min())) / 65535
        assert np.abs(v.array.astype(np.float64) - data).max() <= step * 0.5 + 1e-9
    else:
        np.testing.assert_array_equal(v.array, data)
    assert_geometry_is_vtks(v, img)


def read_with_vtk(vtk, path):
    r = vtk.vtkXMLImageDataReader()
    r.SetFileName(str(path))
    r.Update()
    return r.GetOutput()


@pytest.mark.parametrize("dtype", [np.int16, np.uint8, np.float32])
def test_brickcast_writes_vtk_reads(tmp_path, dtype):
    vtk = pytest.importorskip("vtk")
    from vtkmodules.util.numpy_support import vtk_to_numpy

    data = hu_zyx(dtype) if dtype != np.uint8 else (hu_zyx(np.int16) % 251).astype(np.uint8)
    img = vtk_image(vtk, data)
    src, out = tmp_path / "src.vti", tmp_path / "out.vti"
    write_with_vtk(vtk, img, src, "appended", False, None, 64, "little")
    r = run_cli("convert", str(src), "-o", str(out))
    assert r.returncode == 0, r.stderr
    back = read_with_vtk(vtk, out)
    # brickcast writes extent 0..n-1, so VTK's point (i, j, k) is brickcast's voxel (i, j, k).
    assert back.GetDimensions() == DIMS
    values = vtk_to_numpy(back.GetPointData().GetScalars()).reshape(data.shape)
    if dtype == np.float32:
        # Quantized to 16 bits on the way in: the values within half a step.
        lo, hi = float(data.min()), float(data.max())
        assert np.abs(values - data).max() <= (hi - lo) / 65535 * 0.5 + 1e-9
    else:
        assert values.dtype == data.dtype
        np.testing.assert_array_equal(values, data)
    v = brickcast.load(src)
    for ijk in [(0, 0, 0), (5, 7, 3), (DIMS[0] - 1, DIMS[1] - 1, DIMS[2] - 1)]:
        p, q = [0.0] * 3, [0.0] * 3
        back.TransformIndexToPhysicalPoint(*ijk, p)
        img.TransformIndexToPhysicalPoint(ijk[0] + EXTENT[0], ijk[1] + EXTENT[2], ijk[2] + EXTENT[4], q)
        np.testing.assert_allclose(p, q, atol=1e-9)
        np.testing.assert_allclose(v.affine @ np.array([*ijk, 1.0]), [*p, 1.0], atol=1e-9)
    # And brickcast reads its own file back to the same volume.
    w = brickcast.load(out)
    if dtype == np.float32:
        # Written as Float64 (the values as brickcast holds them); v.array rounds them to float32.
        np.testing.assert_allclose(w.array, v.array, rtol=1e-6)
    else:
        np.testing.assert_array_equal(w.array, v.array)
    np.testing.assert_array_equal(w.affine, v.affine)


def test_from_vtk_keeps_geometry_and_voxels():
    vtk = pytest.importorskip("vtk")
    data = hu_zyx()
    img = vtk_image(vtk, data)
    v = brickcast.Volume.from_vtk(img, modality="CT")
    np.testing.assert_array_equal(v.array, data)
    assert_geometry_is_vtks(v, img)
    assert v.modality == "CT"
    with pytest.raises(TypeError, match="vtkImageData"):
        brickcast.Volume.from_vtk(data)
    # Vectors are not a volume.
    from vtkmodules.util.numpy_support import numpy_to_vtk

    rgb = numpy_to_vtk(np.zeros((data.size, 3), dtype=np.uint8), deep=1)
    rgb.SetName("rgb")
    img.GetPointData().SetScalars(rgb)
    with pytest.raises(ValueError, match="3 components"):
        brickcast.Volume.from_vtk(img)


def test_pyvista_round_trip_and_render_equals_the_file(tmp_path):
    pv = pytest.importorskip("pyvista")
    data = hu_zyx()
    grid = pv.ImageData(dimensions=DIMS, spacing=SPACING, origin=ORIGIN, direction_matrix=DIRECTION)
    grid.point_data["hu"] = data.ravel()
    v = brickcast.Volume.from_vtk(grid)
    np.testing.assert_array_equal(v.array, data)
    # PyVista's point coordinates are brickcast's voxel centres.
    ijk = np.array([[0, 0, 0], [DIMS[0] - 1, 2, 3], [4, DIMS[1] - 1, DIMS[2] - 1]])
    flat = ijk[:, 0] + DIMS[0] * (ijk[:, 1] + DIMS[1] * ijk[:, 2])
    world = (v.affine @ np.c_[ijk, np.ones(3)].T).T[:, :3]
    np.testing.assert_allclose(world, np.asarray(grid.points)[flat], atol=1e-9)
    # Back to pyvista: the same grid.
    g2 = v.to_pyvista()
    assert g2.dimensions == grid.dimensions and g2.active_scalars_name == "values"
    np.testing.assert_allclose(g2.points, grid.points, atol=1e-9)
    np.testing.assert_array_equal(g2.point_data["values"], data.ravel())
    # Rendered from memory and from the .vti PyVista writes: the same image, bit for bit.
    path = tmp_path / "pv.vti"
    grid.save(str(path))
    w = brickcast.load(path)
    cam = brickcast.Camera(azimuth=30, elevation=10)
    a = brickcast.render(v, "ct-bone", cam, size=(48, 40))
    b = brickcast.render(w, "ct-bone", cam, size=(48, 40))
    assert a.any()
    np.testing.assert_array_equal(a, b)


def test_to_pyvista_without_pyvista_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyvista", None)  # makes `import pyvista` fail
    v = brickcast.Volume(hu_zyx())
    with pytest.raises(ImportError, match="pip install pyvista"):
        v.to_pyvista()
