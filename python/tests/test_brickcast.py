"""brickcast's Python API: construction, geometry, CLI pixel identity, errors, GIL, memory.

Run by python/run-tests.sh (which builds the package and the CLI into a venv).
Images are small (tens of pixels a side) so the suite stays quick on 2 cores.
"""

from __future__ import annotations

import ast
import json
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import brickcast
from _helpers import read_png, reset_peak_rss, rss_mib, run_cli, write_nrrd

# A rotated, anisotropic, off-origin grid: mistakes in axis order or
# geometry change the image.
SPACING = (0.8, 0.9, 1.5)
ORIGIN = (-20.0, -25.0, 30.0)
_c, _s = np.cos(np.radians(20)), np.sin(np.radians(20))
DIRECTION = np.array([[_c, -_s, 0.0], [_s, _c, 0.0], [0.0, 0.0, 1.0]])


def ct_array(shape=(36, 40, 44), seed=0) -> np.ndarray:
    """int16 HU indexed [z, y, x]: air, a soft-tissue ellipsoid, a bone core and an off-centre bone blob at +x."""
    z, y, x = np.meshgrid(*[np.linspace(-1, 1, n) for n in shape], indexing="ij")
    r = np.sqrt(x**2 + (1.2 * y) ** 2 + z**2)
    hu = np.full(shape, -1000, dtype=np.int16)
    hu[r < 0.85] = 40
    hu[r < 0.35] = 900
    hu[np.sqrt((x - 0.55) ** 2 + y**2 + (z - 0.3) ** 2) < 0.2] = 1400
    rng = np.random.default_rng(seed)
    hu += rng.integers(-15, 16, size=shape, dtype=np.int16)
    return hu


def ct_volume(array=None, **kw) -> brickcast.Volume:
    return brickcast.Volume(ct_array() if array is None else array, spacing=SPACING, origin=ORIGIN, direction=DIRECTION, **kw)


@pytest.fixture(scope="module")
def renderer():
    return brickcast.Renderer()


# --- construction ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "dtype,values",
    [
        ("uint8", [0, 7, 200, 255]),
        ("int8", [-128, -3, 0, 127]),
        ("uint16", [0, 1000, 40000, 65535]),
        ("int16", [-32768, -1024, 0, 32767]),
        ("uint32", [0, 5, 70000, 70003]),
        ("int32", [-100000, -99990, -70000, -65000]),
        ("float32", [-1.5, 0.0, 0.25, 3.75]),
        ("float64", [-1000.0, -999.0, 0.0, 3071.0]),
    ],
)
def test_every_dtype_round_trips(dtype, values):
    a = np.resize(np.array(values, dtype=dtype), (3, 4, 5))
    v = brickcast.Volume(a)
    assert v.dtype == dtype
    assert v.dims == (5, 4, 3) and v.shape == (3, 4, 5)
    assert v.value_range == (float(a.min()), float(a.max()))
    back = v.array
    assert back.shape == a.shape
    if dtype in ("uint8", "int8", "uint16", "int16"):
        assert back.dtype == a.dtype
        np.testing.assert_array_equal(back, a)
    else:
        # Integral data spanning <= 65536 values is exact; these floats are quantized to 65536 levels.
        step = (a.max() - a.min()) / 65535.0
        np.testing.assert_allclose(back, a, atol=step)


def test_float_nan_is_stored_as_the_minimum():
    a = np.linspace(0, 1, 24, dtype=np.float32).reshape(2, 3, 4)
    a[0, 0, 1] = np.nan
    v = brickcast.Volume(a)
    assert v.array[0, 0, 1] == 0.0
    assert v.value_range == (0.0, 1.0)


def test_c_fortran_and_strided_arrays_give_the_same_volume(renderer):
    c = ct_array()
    f = np.asfortranarray(c)
    assert not f.flags.c_contiguous
    big = np.zeros((c.shape[0] * 2, c.shape[1], c.shape[2] + 3), dtype=np.int16)
    big[::2, :, 3:] = c
    strided = big[::2, :, 3:]
    reversed_view = np.ascontiguousarray(c[::-1, :, ::-1])[::-1, :, ::-1]  # negative strides
    assert reversed_view.strides[0] < 0
    images = []
    for a in (c, f, strided, reversed_view):
        v = ct_volume(a)
        np.testing.assert_array_equal(v.array, c)
        images.append(renderer.render(v, "bone", size=(40, 32)))
    for im in images[1:]:
        np.testing.assert_array_equal(im, images[0])


def test_nibabel_style_xyz_fortran_array_via_transpose():
    c = ct_array()
    xyz = np.asfortranarray(c.transpose(2, 1, 0))  # [x, y, z], x fastest: nibabel's layout
    v = brickcast.Volume(xyz.T)  # .T is a C-ordered [z, y, x] view: no copy before brickcast's own
    assert xyz.T.flags.c_contiguous
    np.testing.assert_array_equal(v.array, c)


def test_misaligned_and_odd_stride_views_are_read_correctly():
    rec = np.zeros((4, 5, 6), dtype=[("tag", "u1"), ("hu", "<i2")])  # packed: "hu" is 1 byte off, stride 3
    rec["hu"] = ct_array((4, 5, 6))
    assert not rec["hu"].flags.aligned
    np.testing.assert_array_equal(brickcast.Volume(rec["hu"]).array, ct_array((4, 5, 6)))
    raw = np.zeros(4 * 5 * 6 * 2 + 1, dtype=np.uint8)
    raw[1:] = np.frombuffer(ct_array((4, 5, 6)).tobytes(), dtype=np.uint8)
    odd = np.frombuffer(raw.data, dtype="<i2", offset=1).reshape(4, 5, 6)
    np.testing.assert_array_equal(brickcast.Volume(odd).array, ct_array((4, 5, 6)))


def test_array_likes_are_accepted():
    nested = ct_array((2, 3, 4)).tolist()
    v = brickcast.Volume(np.array(nested, dtype=np.int16))
    assert v.dims == (4, 3, 2)
    mv = memoryview(np.ascontiguousarray(ct_array((2, 3, 4))))
    assert brickcast.Volume(mv).dims == (4, 3, 2)


def test_axis_convention_x_right_z_up(renderer):
    """array[z, y, x]: a blob at high x is on the image's right (patient left), one at high z at the top."""
    a = np.zeros((32, 32, 32), dtype=np.uint16)
    a[14:18, 14:18, 26:30] = 1000  # high x, mid z
    a[26:30, 14:18, 2:6] = 500  # high z, low x
    im = renderer.render(brickcast.Volume(a), "gray", mode="mip", size=(64, 64))[..., 0].astype(int)
    high_x_rows = np.nonzero(im[:, 32:].max(axis=1) > 200)[0]
    high_z_rows = np.nonzero(im[:, :32].max(axis=1) > 60)[0]
    assert high_x_rows.size and high_z_rows.size, "both blobs visible, on opposite halves"
    assert im[:, :32].max() < 200, "the brighter (high-x) blob is not on the left"
    assert 22 < high_x_rows.mean() < 42, "the mid-z blob is at mid height"
    assert high_z_rows.max() < 32, "the high-z blob is in the upper half"


def test_geometry_properties():
    v = ct_volume()
    assert v.spacing == pytest.approx(SPACING)
    assert v.origin == pytest.approx(ORIGIN)
    np.testing.assert_allclose(v.direction, DIRECTION)
    aff = v.affine
    np.testing.assert_allclose(aff[:3, :3], DIRECTION * np.array(SPACING))
    np.testing.assert_allclose(aff[:3, 3], ORIGIN)
    # 9 numbers in row-major order (SimpleITK's GetDirection) mean the same matrix.
    w = brickcast.Volume(ct_array(), spacing=SPACING, origin=ORIGIN, direction=tuple(DIRECTION.ravel()))
    np.testing.assert_allclose(w.direction, DIRECTION)
    info = v.info()
    assert info["dims"] == [44, 40, 36] and info["dtype"] == "int16" and info["format"] == "numpy"
    assert info["value_mapping"] == {"scale": 1.0, "offset": -32768.0}
    assert info["memory_bytes"] == v.nbytes == 44 * 40 * 36 * 2
    assert "dims=(x=44, y=40, z=36)" in repr(v)


def test_volume_is_immutable():
    v = ct_volume()
    with pytest.raises(AttributeError):
        v.spacing = (1, 1, 1)


# --- transfer functions and cameras ---------------------------------------------------------------


def test_presets_match_the_cli():
    names = list(brickcast.presets())
    assert names[:2] == ["bone", "skin"] and "mr-ramp" in names
    for n in names:
        tf = brickcast.TransferFunction.preset(n, value_range=(0.0, 1000.0))
        assert tf.unit_distance > 0 and tf.colors and tf.opacities


def test_slicer_presets_by_name_with_their_shading_and_lighting():
    names = list(brickcast.presets())
    assert len(names) == 33 and "CT-Coronary-Arteries-3" in names
    tf = brickcast.TransferFunction.preset("ct-soft-tissue")  # Slicer's, any case
    # Lighting is f32 in the core: 0.2 comes back as 0.20000000298….
    assert tf.shading is False
    assert tf.lighting == pytest.approx({"ambient": 0.2, "diffuse": 1.0, "specular": 0.0, "specular_power": 1.0})
    v = ct_volume()
    r = brickcast.Renderer(threads=1)
    flat = r.render(v, "CT-Bone", size=(48, 40), shading=False)
    lit = r.render(v, "CT-Bone", size=(48, 40))
    shiny = r.render(v, "CT-Bone", size=(48, 40), specular=1.0)
    assert not np.array_equal(flat, lit) and not np.array_equal(lit, shiny)
    # The .vp.json round trip keeps the function and its material: same image.
    back = brickcast.TransferFunction.from_slicer(tf.to_slicer_json("mine"))
    assert back.opacities == tf.opacities and back.shading is False
    same = brickcast.TransferFunction.from_slicer(brickcast.TransferFunction.preset("CT-Bone").to_slicer_json())
    assert np.array_equal(r.render(v, same, size=(48, 40)), lit)
    with pytest.raises(ValueError, match="count says 6"):
        brickcast.TransferFunction.from_slicer("1\n1\n0.9\n0.1\n0.2\n10\n6 0 0 100 1\n4 0 1 255 1\n8 0 0 0 0 100 1 1 1\n", vp=True)


def test_gradient_opacity_and_lighting_in_the_constructor():
    tf = brickcast.TransferFunction(
        colors=[(-1000, 1, 1, 1)],
        opacities=[(-1000, 0.0), (300, 0.5)],
        gradient_opacities=[(0, 0.0), (50, 1.0)],
        shading=True,
        lighting={"ambient": 0.3, "specular": 0.0},
    )
    assert tf.gradient_opacities == [(0.0, 0.0), (50.0, 1.0)]
    assert tf.lighting["ambient"] == pytest.approx(0.3) and tf.lighting["specular"] == 0.0
    assert json.loads(tf.to_json())["gradient_opacities"] == [[0.0, 0.0], [50.0, 1.0]]
    with pytest.raises(ValueError):
        brickcast.TransferFunction(colors=[(0, 1, 1, 1)], opacities=[(0, 1)], gradient_opacities=[(-5, 0.5)])


def test_transfer_function_json_round_trip():
    tf = brickcast.TransferFunction(
        colors=[(-1000, 0, 0, 0), (300, 1, 0.5, 0.25)], opacities=np.array([[-1000, 0.0], [300, 0.4]]), unit_distance=2.0
    )
    text = tf.to_json()
    u = brickcast.TransferFunction.from_json(text)
    assert u.colors == tf.colors and u.opacities == tf.opacities and u.unit_distance == 2.0
    assert u.revision != tf.revision
    assert json.loads(text)["unit_distance"] == 2.0


def test_camera_validates_on_set():
    cam = brickcast.Camera(azimuth=10, elevation=5, zoom=1.5, projection="perspective")
    assert cam.projection == "perspective" and cam.orbited(20).azimuth == 30
    cam.azimuth = 45
    assert cam.azimuth == 45
    with pytest.raises(ValueError, match="zoom"):
        cam.zoom = 0
    assert cam.zoom == 1.5, "a rejected value leaves the camera unchanged"
    with pytest.raises(ValueError, match="projection"):
        brickcast.Camera(projection="fisheye")
    with pytest.raises(ValueError, match="finite"):
        brickcast.Camera(azimuth=float("nan"))
    assert brickcast.Camera(pan=(0.1, 0.0)) != brickcast.Camera()


# --- the same image as the CLI ----------------------------------------------------------------------


def _cli_png(tmp_path, *args) -> np.ndarray:
    out = tmp_path / f"cli-{len(list(tmp_path.iterdir()))}.png"
    run_cli("render", *args, "-o", out)
    return read_png(out)


def _assert_same(py: np.ndarray, cli: np.ndarray):
    assert py.dtype == np.uint8 and py.shape[:2] == cli.shape[:2] and cli.shape[2] == 3
    assert (py[..., 3] == 255).all()
    diff = np.argwhere(py[..., :3] != cli)
    assert diff.size == 0, f"{len(diff)} channel values differ, first at {diff[:3].tolist()}"
    assert cli.max() > 0, "a blank image proves nothing"


def test_cli_identity_phantom_defaults(tmp_path):
    py = brickcast.render(brickcast.phantom((48, 48, 48)), size=(56, 40))
    _assert_same(py, _cli_png(tmp_path, "--phantom-size", "48,48,48", "--size", "56x40"))


def test_cli_identity_numpy_volume_with_geometry(tmp_path, renderer):
    a = ct_array()
    nrrd = tmp_path / "ct.nrrd"
    write_nrrd(nrrd, a, SPACING, ORIGIN, DIRECTION)
    args = ["--size", "48x40", "--preset", "skin", "--azimuth", "30", "--elevation", "-15", "--background", "0.1,0.2,0.3"]
    cli = _cli_png(tmp_path, nrrd, *args)
    cam = brickcast.Camera(azimuth=30, elevation=-15)
    tf = brickcast.TransferFunction.preset("skin")
    _assert_same(renderer.render(ct_volume(a), tf, cam, size=(48, 40), background=(0.1, 0.2, 0.3)), cli)
    # Fortran order, and the file through brickcast.load, give the same pixels.
    _assert_same(renderer.render(ct_volume(np.asfortranarray(a)), tf, cam, size=(48, 40), background=(0.1, 0.2, 0.3)), cli)
    loaded = brickcast.load(nrrd)
    np.testing.assert_array_equal(loaded.array, a)
    assert loaded.spacing == pytest.approx(SPACING) and loaded.origin == pytest.approx(ORIGIN)
    _assert_same(renderer.render(loaded, tf, cam, size=(48, 40), background=(0.1, 0.2, 0.3)), cli)


@pytest.mark.parametrize(
    "mode,projection,extra",
    [
        ("mip", "perspective", {"zoom": 1.4, "roll": 10}),
        ("minip", "ortho", {"azimuth": 90, "preset": "ct-gray"}),
        ("average", "ortho", {"elevation": 60}),
        ("composite", "perspective", {"azimuth": -40, "dolly": 1.2}),
    ],
)
def test_cli_identity_modes_and_projections(tmp_path, renderer, mode, projection, extra):
    a = ct_array()
    if mode == "minip":
        a[a < -500] = -300  # no air: a MinIP through air is black everywhere
    nrrd = tmp_path / "ct.nrrd"
    write_nrrd(nrrd, a, SPACING, ORIGIN, DIRECTION)
    args = ["--size", "40x36", "--mode", mode, "--projection", projection]
    for k, v in extra.items():
        args += [f"--{k}", str(v)]
    cli = _cli_png(tmp_path, nrrd, *args)
    cam_kw = {k: v for k, v in extra.items() if k not in ("dolly", "preset")}
    cam = brickcast.Camera(projection=projection, dolly=extra.get("dolly", 1.0), **cam_kw)
    _assert_same(renderer.render(ct_volume(a), extra.get("preset"), cam, size=(40, 36), mode=mode), cli)


def test_cli_identity_quality_flags_and_tf_json(tmp_path, renderer):
    a = ct_array()
    nrrd = tmp_path / "ct.nrrd"
    write_nrrd(nrrd, a, SPACING, ORIGIN, DIRECTION)
    tf = brickcast.TransferFunction(
        colors=[(-1000, 0, 0, 0), (0, 0.8, 0.4, 0.3), (1400, 1, 1, 0.9)], opacities=[(-500, 0), (0, 0.05), (900, 0.6)]
    )
    tf_path = tmp_path / "tf.json"
    tf_path.write_text(tf.to_json())
    args = ["--tf", tf_path, "--size", "36x36", "--jitter", "off", "--ert", "1", "--sample-distance", "0.6"]
    # --accel arrived with §5; an older CLI renders with the core's default (all).
    accel = ["--accel", "none"] if "--accel" in run_cli("render", "--help").stdout else []
    for shading in ("on", "off"):
        cli = _cli_png(tmp_path, nrrd, *args, "--shading", shading, "--gradient", "sobel", *accel)
        py = renderer.render(
            ct_volume(a),
            tf,
            size=(36, 36),
            shading=shading == "on",
            jitter=False,
            ert=1.0,
            sample_distance=0.6,
            gradient="sobel",
            accel="none" if accel else "all",
        )
        _assert_same(py, cli)
    # Clipping: the crop box and clip plane in world mm.
    crop, clip = "-30,-30,20,10,10,70", "0,0,50,0,0,-1"
    cli = _cli_png(tmp_path, nrrd, "--size", "36x36", "--crop", crop, "--clip", clip)
    py = renderer.render(
        ct_volume(a), size=(36, 36), crop=[float(x) for x in crop.split(",")], clip=[float(x) for x in clip.split(",")]
    )
    _assert_same(py, cli)
    # Nearest-neighbour sampling: the CLI's --interpolation nearest, not the linear image.
    if "--interpolation" in run_cli("render", "--help").stdout:
        cli = _cli_png(tmp_path, nrrd, "--size", "36x36", "--interpolation", "nearest")
        py = renderer.render(ct_volume(a), size=(36, 36), interpolation="nearest")
        _assert_same(py, cli)
        assert not np.array_equal(py, renderer.render(ct_volume(a), size=(36, 36)))
    with pytest.raises(ValueError, match="interpolation"):
        renderer.render(ct_volume(a), size=(8, 8), interpolation="cubic")
    # Pre-integrated segments: the CLI's --quality high, not the exact image.
    cli = _cli_png(tmp_path, nrrd, "--size", "36x36", "--quality", "high")
    py = renderer.render(ct_volume(a), size=(36, 36), quality="high")
    _assert_same(py, cli)
    assert not np.array_equal(py, renderer.render(ct_volume(a), size=(36, 36)))
    with pytest.raises(ValueError, match="quality"):
        renderer.render(ct_volume(a), size=(8, 8), quality="best")


def test_cli_identity_float32_raw(tmp_path, renderer):
    """float32 goes through brickcast's streaming quantization; the CLI through Volume::from_f64_values."""
    a = (ct_array().astype(np.float32) * 0.37 + 0.125).astype(np.float32)
    raw = tmp_path / "ct.f32"
    raw.write_bytes(a.astype("<f4").tobytes())
    args = ["--raw-dims", "44,40,36", "--raw-type", "float32", "--raw-spacing", "0.8,0.9,1.5", "--size", "40x40", "--preset", "gray"]
    cli = _cli_png(tmp_path, raw, *args, "--mode", "mip")
    v = brickcast.Volume(a, spacing=SPACING)
    assert v.value_range == pytest.approx((float(a.min()), float(a.max())))
    _assert_same(renderer.render(v, "gray", size=(40, 40), mode="mip"), cli)
    loaded = brickcast.load(raw, raw_dims=(44, 40, 36), raw_type="float32", raw_spacing=SPACING)
    np.testing.assert_array_equal(loaded.array, v.array)


# --- outputs ------------------------------------------------------------------------------------------


def test_output_kinds(renderer):
    v = ct_volume()
    f = renderer.render(v, "bone", size=(30, 20), dtype="float32")
    assert f.dtype == np.float32 and f.shape == (20, 30, 4)
    u = renderer.render(v, "bone", size=(30, 20))
    want = (np.clip(f[..., :3] + (1 - np.clip(f[..., 3:], 0, 1)) * 0.0, 0, 1) * 255 + 0.5).astype(np.uint8)
    np.testing.assert_array_equal(u[..., :3], want)
    t = renderer.render(v, "bone", size=(30, 20), transparent=True)
    np.testing.assert_array_equal(t[..., 3], (np.clip(f[..., 3], 0, 1) * 255 + 0.5).astype(np.uint8))
    png = brickcast.encode_png(u)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_encode_png_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    for channels in (3, 4):
        im = rng.integers(0, 256, size=(9, 13, channels), dtype=np.uint8)
        p = tmp_path / f"x{channels}.png"
        brickcast.save_png(p, im)
        np.testing.assert_array_equal(read_png(p), im)


# --- caching ------------------------------------------------------------------------------------------


def test_same_volume_is_bricked_once():
    r = brickcast.Renderer()
    v = ct_volume()
    a = r.render(v, "bone", size=(24, 24))
    r.render(v, "skin", brickcast.Camera(azimuth=50), size=(24, 24))
    r.render(v, brickcast.TransferFunction.preset("soft-tissue"), size=(32, 16), mode="mip")
    s = r.stats()
    assert s["brickings"] == 1 and s["frames"] == 3 and s["layout_bytes"] >= v.nbytes
    # A changed transfer function and back: same pixels as the first frame.
    np.testing.assert_array_equal(r.render(v, "bone", size=(24, 24)), a)
    w = ct_volume()  # equal contents, but a new object: new bricks
    np.testing.assert_array_equal(r.render(w, "bone", size=(24, 24)), a)
    assert r.stats()["brickings"] == 2
    r.clear()
    assert r.stats()["layout_bytes"] == 0
    np.testing.assert_array_equal(r.render(w, "bone", size=(24, 24)), a)


@pytest.mark.parametrize("kw", [dict(threads=1, smt=1), dict(threads=2, smt=2), dict(layout="linear"), dict(brick=(8, 16, 4))])
def test_every_engine_gives_the_same_image(kw):
    v = ct_volume()
    want = brickcast.Renderer(threads=1, smt=1, traversal="ray", layout="linear").render(v, size=(32, 28), accel="none")
    np.testing.assert_array_equal(brickcast.Renderer(**kw).render(v, size=(32, 28)), want)


@pytest.mark.parametrize(
    "accel", ["all", "none", {"skip_octree": False}, {"entry_points": False, "gradient_cache": "cell"}, {"invisibility_cache": False}]
)
def test_acceleration_switches_do_not_change_the_image(renderer, accel):
    v = ct_volume()
    cam = brickcast.Camera(azimuth=35, elevation=20)
    want = renderer.render(v, "bone", cam, size=(32, 28), accel="none")
    np.testing.assert_array_equal(renderer.render(v, "bone", cam, size=(32, 28), accel=accel), want)


# --- errors -------------------------------------------------------------------------------------------


@pytest.mark.parametrize("dtype", [bool, np.int64, np.uint64, np.float16, np.complex64, object])
def test_wrong_dtype_is_a_type_error(dtype):
    with pytest.raises(TypeError, match="dtype"):
        brickcast.Volume(np.zeros((3, 3, 3), dtype=dtype))


def test_non_native_byte_order_is_a_type_error_with_a_hint():
    with pytest.raises(TypeError, match="byte order"):
        brickcast.Volume(np.zeros((3, 3, 3), dtype=">i2"))


@pytest.mark.parametrize("shape", [(4, 4), (2, 3, 4, 5), (4,), ()])
def test_wrong_dimensionality_is_a_value_error(shape):
    with pytest.raises(ValueError, match="3D"):
        brickcast.Volume(np.zeros(shape, dtype=np.int16))


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(spacing=(1, 0, 1)), "spacing"),
        (dict(spacing=(1, float("nan"), 1)), "spacing"),
        (dict(spacing=(1, -1, 1)), "spacing"),
        (dict(spacing=(1, 1)), "spacing"),
        (dict(spacing="abc"), "spacing"),
        (dict(origin=(0, float("inf"), 0)), "origin"),
        (dict(direction=np.zeros((3, 3))), "direction"),
        (dict(direction=np.eye(2)), "direction"),
    ],
)
def test_bad_geometry_is_a_value_error(kw, match):
    with pytest.raises(ValueError, match=match):
        brickcast.Volume(np.zeros((3, 3, 3), dtype=np.int16), **kw)


def test_too_small_axis_is_a_value_error():
    with pytest.raises(ValueError, match="at least 2"):
        brickcast.Volume(np.zeros((1, 5, 5), dtype=np.int16))


@pytest.mark.parametrize(
    "kw,exc,match",
    [
        (dict(size=(0, 10)), ValueError, "size"),
        (dict(size=(10, 20000)), ValueError, "size"),
        (dict(tf="ct-bonez"), ValueError, "unknown preset 'ct-bonez'"),
        (dict(tf=42), TypeError, "tf"),
        (dict(mode="xray"), ValueError, "blend mode"),
        (dict(background=(2, 0, 0)), ValueError, "background"),
        (dict(dtype="uint16"), ValueError, "dtype"),
        (dict(sample_distance=0.0), ValueError, "sample distance"),
        (dict(sample_distance=float("nan")), ValueError, "sample distance"),
        (dict(ert=0.0), ValueError, "termination"),
        (dict(gradient="magic"), ValueError, "gradient"),
        (dict(crop=(1, 2, 3)), ValueError, "crop"),
        (dict(crop=(0, 0, 0, -1, 1, 1)), ValueError, "crop"),
        (dict(accel="some"), ValueError, "accel"),
        (dict(accel={"skip_blocks": True, "warp": True}), ValueError, "unknown field"),
        (dict(accel={"gradient_cache": "everywhere"}), ValueError, "accel"),
        (dict(accel=3), TypeError, "accel"),
    ],
)
def test_bad_render_arguments(renderer, kw, exc, match):
    with pytest.raises(exc, match=match):
        renderer.render(ct_volume(), **kw)


def test_bad_constructor_arguments():
    with pytest.raises(ValueError, match="unknown preset"):
        brickcast.TransferFunction.preset("ct-bonez")
    with pytest.raises(ValueError, match="value range"):
        brickcast.TransferFunction.preset("mr-ramp")
    with pytest.raises(ValueError, match="alpha"):
        brickcast.TransferFunction(colors=[(0, 1, 1, 1)], opacities=[(0, 1.5)])
    with pytest.raises(ValueError, match="4 numbers"):
        brickcast.TransferFunction(colors=[(0, 1, 1)], opacities=[(0, 1)])
    with pytest.raises(ValueError, match="JSON"):
        brickcast.TransferFunction.from_json("{")
    with pytest.raises(ValueError, match="brick"):
        brickcast.Renderer(brick=24)
    with pytest.raises(ValueError, match="thread"):
        brickcast.Renderer(threads=0)
    with pytest.raises(ValueError, match="size|2 voxels|at least"):
        brickcast.phantom((1, 8, 8))


def test_load_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        brickcast.load(tmp_path / "missing.nrrd")
    bad = tmp_path / "bad.nrrd"
    bad.write_bytes(b"NRRD0004\ntype: short\ndimension: 3\nsizes: 100 100 100\nencoding: raw\n\n\x00\x00")
    with pytest.raises(ValueError, match="bad.nrrd"):
        brickcast.load(bad)
    with pytest.raises(ValueError, match="raw_type"):
        brickcast.load(bad, raw_dims=(2, 2, 2))


# --- threads, GIL and memory --------------------------------------------------------------------


def test_gil_is_released_while_rendering():
    """A Python thread keeps running while a render runs: the longest pause it sees is far below the render time."""
    v = brickcast.phantom((128, 128, 128))
    r = brickcast.Renderer(threads=1, smt=1)  # leaves the other core to the ticker
    r.render(v, size=(8, 8))  # brick outside the measurement
    gaps, stop = [], threading.Event()

    def ticker():
        last = time.perf_counter()
        while not stop.is_set():
            now = time.perf_counter()
            gaps.append(now - last)
            last = now

    t = threading.Thread(target=ticker)
    t.start()
    time.sleep(0.05)
    t0 = time.perf_counter()
    # 384² took 0.07 s with the AVX-512 kernel: 1024² on one core, ~0.5 s.
    r.render(v, size=(1024, 1024), accel="none")
    elapsed = time.perf_counter() - t0
    stop.set()
    t.join()
    assert elapsed > 0.1, f"render too quick ({elapsed:.3f} s) to show anything"
    assert max(gaps) < elapsed / 3, f"ticker stalled {max(gaps):.3f} s during a {elapsed:.3f} s render"
    assert len(gaps) > 1000


def test_concurrent_renders_from_threads_are_correct():
    v = ct_volume()
    r = brickcast.Renderer()
    want = r.render(v, size=(24, 24))
    out = [None] * 4

    def job(i):
        out[i] = r.render(v, size=(24, 24))

    ts = [threading.Thread(target=job, args=(i,)) for i in range(4)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    for o in out:
        np.testing.assert_array_equal(o, want)
    assert r.stats()["brickings"] == 1


def test_no_leak_over_100_renders():
    v = ct_volume()
    r = brickcast.Renderer()
    for _ in range(10):
        r.render(v, size=(64, 64))
    before = rss_mib()
    for i in range(100):
        r.render(v, "bone", brickcast.Camera(azimuth=i), size=(64, 64))
        brickcast.TransferFunction.preset("skin")
    grown = rss_mib() - before
    assert grown < 4.0, f"RSS grew {grown:.1f} MiB over 100 renders"


@pytest.mark.parametrize("kind", ["int16-C", "int16-F", "float32-C", "uint8-F"])
def test_large_array_is_copied_once(kind):
    """Peak RSS while building a Volume from a 32 MiB-output array: the stored samples and nothing more."""
    dtype, order = kind.split("-")
    shape = (128, 256, 512)
    a = np.ones(shape, dtype=dtype, order=order)
    a[::7] = 3
    out_mib = a.size * 2 / 2**20
    if not reset_peak_rss():
        pytest.skip("cannot reset VmHWM here")
    before = rss_mib()
    v = brickcast.Volume(a)
    peak = rss_mib("VmHWM") - before
    assert v.nbytes == a.size * 2
    assert peak < out_mib * 1.15 + 2, f"{kind}: peak {peak:.1f} MiB for {out_mib:.0f} MiB of stored samples"


# --- the stubs ------------------------------------------------------------------------------------


def test_stubs_name_what_the_module_has():
    stub = Path(brickcast.__file__).with_name("_native.pyi")
    tree = ast.parse(stub.read_text())
    for node in tree.body:
        if isinstance(node, (ast.ClassDef, ast.FunctionDef)):
            obj = getattr(brickcast._native, node.name)
            if isinstance(node, ast.ClassDef):
                for item in node.body:
                    if isinstance(item, ast.FunctionDef) and not item.name.startswith("__"):
                        assert hasattr(obj, item.name), f"{node.name}.{item.name}"
    assert (Path(brickcast.__file__).with_name("py.typed")).exists()
    for name in brickcast.__all__:
        assert hasattr(brickcast, name), name


# --- real data (fetched by scripts/fetch-sample-data.sh, as .ci/run does) -------------------------

DATA = Path(__file__).resolve().parents[2] / "data"


@pytest.mark.parametrize("name", ["lidc-idri-0001", "CTChest4.nrrd"])
def test_cli_identity_real_ct(tmp_path, renderer, name):
    """A DICOM series folder and a 3D Slicer NRRD: brickcast.load + render equals `brickcast render`."""
    path = DATA / name
    if not path.exists():
        pytest.skip(f"{path} not fetched (scripts/fetch-sample-data.sh)")
    v = brickcast.load(path)
    info = v.info()
    assert len(info["dims"]) == 3 and min(info["dims"]) >= 2 and v.value_range[0] < -500
    args = ["--size", "64x48", "--azimuth", "20", "--elevation", "10"]
    cli = _cli_png(tmp_path, path, *args)
    _assert_same(renderer.render(v, None, brickcast.Camera(azimuth=20, elevation=10), size=(64, 48)), cli)
    # The same voxels handed over as numpy keep the image.
    w = brickcast.Volume(v.array, spacing=v.spacing, origin=v.origin, direction=v.direction, modality=v.modality)
    _assert_same(renderer.render(w, None, brickcast.Camera(azimuth=20, elevation=10), size=(64, 48)), cli)


def test_background_transparent_is_transparent_true(renderer):
    v = ct_volume()
    a = renderer.render(v, "ct-bone", size=(30, 20), background="transparent", ert=1.0)
    b = renderer.render(v, "ct-bone", size=(30, 20), transparent=True, ert=1.0)
    np.testing.assert_array_equal(a, b)
    # Rays that see nothing are alpha 0 with no colour; rays through the bone
    # core are opaque (no early termination, which would stop at 0.99).
    nothing = a[..., 3] == 0
    assert nothing.any() and (a[nothing][:, :3] == 0).all()
    assert (a[..., 3] == 255).any()
    with pytest.raises(ValueError, match="transparent"):
        renderer.render(v, "ct-bone", size=(8, 8), background="clear")
    with pytest.raises(ValueError, match="contradict"):
        renderer.render(v, "ct-bone", size=(8, 8), background=(1, 1, 1), transparent=True)
    with pytest.raises(ValueError, match="float32"):
        renderer.render(v, "ct-bone", size=(8, 8), background="transparent", dtype="float32")


def test_volume_repr_png_is_the_default_render(tmp_path):
    v = ct_volume()
    data = v._repr_png_()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    p = tmp_path / "thumb.png"
    p.write_bytes(data)
    np.testing.assert_array_equal(read_png(p), brickcast.render(v, size=(256, 256)))
