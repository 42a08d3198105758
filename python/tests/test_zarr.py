"""OME-Zarr: stores written by zarr-python and ome-zarr-py load as the same numpy array handed over directly,
and `brickcast convert -o x.ome.zarr` opens in zarr-python with the source's values (issue 15).

run-tests.sh installs the pinned zarr and ome-zarr; the tests skip only when they are absent.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import brickcast
from _helpers import run_cli

SPACING_XYZ = (0.8, 0.9, 1.25)
ORIGIN_XYZ = (-20.0, 12.5, 30.0)


def values_zyx(dtype, shape=(12, 14, 16)) -> np.ndarray:
    z, y, x = np.meshgrid(*[np.arange(n) for n in shape], indexing="ij")
    v = (x * 37 - y * 11 + z * 53) % 2000 - 1000  # asymmetric: axis mix-ups show
    if dtype == np.float32:
        return (v * 0.37 + 0.125).astype(np.float32)
    return v.astype(dtype)


def assert_like_numpy(path, arr, spacing_xyz=SPACING_XYZ, origin_xyz=ORIGIN_XYZ):
    """brickcast.load(path) gives what brickcast.Volume(arr) gives: voxels, dtype, geometry."""
    w = brickcast.load(path)
    v = brickcast.Volume(arr, spacing=spacing_xyz, origin=origin_xyz)
    assert w.dims == v.dims == arr.shape[::-1]
    np.testing.assert_array_equal(w.array, v.array)
    assert w.dtype == v.dtype
    assert w.spacing == pytest.approx(spacing_xyz, rel=1e-12)
    assert w.origin == pytest.approx(origin_xyz, rel=1e-12, abs=1e-12)
    np.testing.assert_array_equal(w.direction, np.eye(3))
    return w


def transforms(scale_factor=1.0, unit_per_mm=1.0):
    zyx_scale = [s * scale_factor * unit_per_mm for s in SPACING_XYZ[::-1]]
    zyx_translation = [t * unit_per_mm for t in ORIGIN_XYZ[::-1]]
    return [{"type": "scale", "scale": zyx_scale}, {"type": "translation", "translation": zyx_translation}]


@pytest.mark.parametrize(
    "fmt,dtype,chunks,unit,mm",
    [
        ("0.4", np.int16, (1, 14, 16), "millimeter", 1.0),  # Zarr v2, one slice per chunk
        ("0.4", np.float32, (8, 8, 8), "micrometer", 1e-3),
        ("0.5", np.int16, (5, 6, 7), "centimeter", 10.0),  # Zarr v3, chunks that do not divide the shape
        ("0.5", np.float32, (1, 14, 16), "millimeter", 1.0),
    ],
)
def test_ome_zarr_py_store_loads_like_numpy(tmp_path, fmt, dtype, chunks, unit, mm):
    zarr = pytest.importorskip("zarr")
    pytest.importorskip("ome_zarr")
    from ome_zarr import format as ome_format
    from ome_zarr import writer

    arr = values_zyx(dtype)
    path = tmp_path / "img.ome.zarr"
    f = ome_format.FormatV04() if fmt == "0.4" else ome_format.FormatV05()
    group = zarr.open_group(str(path), mode="w", zarr_format=2 if fmt == "0.4" else 3)
    # ome-zarr-py's own geometry API (it writes no translation: origin 0).
    writer.write_image(
        arr,
        group,
        scale_factors=[],
        fmt=f,
        axes=["z", "y", "x"],
        scale=dict(zip("zyx", SPACING_XYZ[::-1])),
        axes_units={a: unit for a in "zyx"},
        storage_options={"chunks": chunks},
    )
    on_disk = (path / "zarr.json").exists(), (path / ".zattrs").exists()
    assert on_disk == ((fmt == "0.5"), (fmt == "0.4"))
    spacing_mm = tuple(s * mm for s in SPACING_XYZ)
    w = assert_like_numpy(path, arr, spacing_xyz=spacing_mm, origin_xyz=(0.0, 0.0, 0.0))
    assert any(f"OME-Zarr {fmt}" in n for n in w.info()["notes"]), w.info()["notes"]
    assert any("identity direction" in n for n in w.info()["notes"])


@pytest.mark.parametrize("zarr_format", [2, 3])
def test_zarr_python_store_in_micrometres_with_blosc_or_sharding(tmp_path, zarr_format):
    zarr = pytest.importorskip("zarr")
    arr = values_zyx(np.int16, shape=(9, 10, 11))
    path = tmp_path / "um.zarr"
    group = zarr.open_group(str(path), mode="w", zarr_format=zarr_format)
    if zarr_format == 2:
        from numcodecs import Blosc

        group.create_array("s0", data=arr, chunks=(4, 4, 4), compressors=Blosc(cname="lz4", clevel=5))
    else:
        group.create_array("s0", data=arr, chunks=(3, 5, 11), shards=(9, 10, 11))
    axes = [{"name": n, "type": "space", "unit": "micrometer"} for n in "zyx"]
    ms = [{"axes": axes, "datasets": [{"path": "s0", "coordinateTransformations": transforms(unit_per_mm=1000.0)}]}]
    if zarr_format == 2:
        ms[0]["version"] = "0.4"
        group.attrs["multiscales"] = ms
    else:
        group.attrs["ome"] = {"version": "0.5", "multiscales": ms}
    assert_like_numpy(path, arr)


def test_convert_output_opens_in_zarr_python_with_the_source_values(tmp_path):
    zarr = pytest.importorskip("zarr")
    src = brickcast.phantom((40, 30, 20))
    out = tmp_path / "ph.ome.zarr"
    run_cli("convert", "--phantom-size", "40,30,20", "--chunk", "16", "-o", out)
    group = zarr.open_group(str(out), mode="r")
    assert group.metadata.zarr_format == 3
    ome = group.attrs["ome"]
    assert ome["version"] == "0.5"
    level0 = group["0"]
    assert level0.dtype == np.int16 and level0.chunks == (16, 16, 16)
    np.testing.assert_array_equal(level0[:], src.array)  # HU, as the phantom holds them
    datasets = ome["multiscales"][0]["datasets"]
    assert [d["path"] for d in datasets] == ["0", "1", "2"]
    assert group["1"].shape == (10, 15, 20) and group["2"].shape == (5, 8, 10)
    # Level 1 is the 2x mean of level 0 (rounded half up).
    blocks = src.array.astype(np.float64).reshape(10, 2, 15, 2, 20, 2).mean(axis=(1, 3, 5))
    np.testing.assert_array_equal(group["1"][:], np.floor(blocks + 0.5).astype(np.int16))
    scale0 = datasets[0]["coordinateTransformations"][0]["scale"]
    assert scale0 == pytest.approx(src.spacing[::-1])
    # brickcast's own attributes: LPS geometry, per-chunk min/max in data values.
    b = group.attrs["brickcast"]
    assert b["origin"] == pytest.approx(src.origin) and b["space"] == "LPS"
    mm = level0.attrs["brickcast"]["chunk_min_max"]
    assert mm["chunks"] == [2, 2, 3]
    assert mm["min"][0] == src.array[:16, :16, :16].min() and mm["max"][-1] == src.array[16:, 16:, 32:].max()
    # And back through brickcast: the same volume.
    w = brickcast.load(out)
    np.testing.assert_array_equal(w.array, src.array)
    assert w.spacing == pytest.approx(src.spacing) and w.origin == pytest.approx(src.origin)
    # A coarser level, by number or by memory budget (about 5 bytes a voxel to render).
    w1 = brickcast.load(out, level=1)
    np.testing.assert_array_equal(w1.array, group["1"][:])
    assert w1.spacing == pytest.approx(tuple(2 * s for s in src.spacing))
    assert brickcast.load(out, memory_budget=20 * 15 * 10 * 5).array.shape == (10, 15, 20)
    assert brickcast.load(out, memory_budget="1MiB").array.shape == (20, 30, 40)
    with pytest.raises(ValueError, match="more than the memory budget"):
        brickcast.load(out, memory_budget="100B")
    with pytest.raises(ValueError, match="levels 0 to 2"):
        brickcast.load(out, level=3)
    info = json.loads(run_cli("info", "--json", out).stdout)
    assert info["format"] == "ome-zarr" and info["dtype"] == "int16"
    assert any("brickcast's attributes" in n for n in info["notes"])
