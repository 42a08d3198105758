"""Geometry from SimpleITK and nibabel images, and the examples (each skips when its package is missing)."""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import brickcast
from _helpers import read_png

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SPACING = (0.8, 0.9, 1.5)
ORIGIN = (-20.0, -25.0, 30.0)
_c, _s = np.cos(np.radians(20)), np.sin(np.radians(20))
DIRECTION = np.array([[_c, -_s, 0.0], [_s, _c, 0.0], [0.0, 0.0, 1.0]])


def hu_zyx(shape=(20, 24, 28)) -> np.ndarray:
    z, y, x = np.meshgrid(*[np.linspace(-1, 1, n) for n in shape], indexing="ij")
    hu = np.where(x**2 + y**2 + z**2 < 0.7, 600, -1000).astype(np.int16)
    hu[(x > 0.4) & (np.abs(y) < 0.3) & (z > 0.2)] = 1500  # asymmetric: axis mix-ups show
    return hu


# --- SimpleITK --------------------------------------------------------------------------------------


def test_simpleitk_geometry_carries_over(tmp_path):
    sitk = pytest.importorskip("SimpleITK")
    hu = hu_zyx()
    img = sitk.GetImageFromArray(hu)
    img.SetSpacing(SPACING)
    img.SetOrigin(ORIGIN)
    img.SetDirection(tuple(DIRECTION.ravel()))
    v = brickcast.from_simpleitk(img)
    assert v.dims == img.GetSize()
    assert v.spacing == pytest.approx(SPACING) and v.origin == pytest.approx(ORIGIN)
    np.testing.assert_allclose(v.direction, DIRECTION)
    np.testing.assert_array_equal(v.array, hu)
    # ITK's own index -> physical point agrees with brickcast's affine.
    for ijk in [(0, 0, 0), (27, 0, 0), (3, 17, 11)]:
        p = np.array(img.TransformIndexToPhysicalPoint(ijk))
        np.testing.assert_allclose(v.affine @ np.array([*ijk, 1.0]), [*p, 1.0], atol=1e-9)
    # The same image written by ITK and read by brickcast.load: same volume, same pixels.
    for ext in (".nrrd", ".nii.gz", ".mha"):
        path = tmp_path / f"img{ext}"
        sitk.WriteImage(img, str(path))
        w = brickcast.load(path)
        np.testing.assert_array_equal(w.array, hu, err_msg=ext)
        assert w.spacing == pytest.approx(SPACING, abs=1e-5) and w.origin == pytest.approx(ORIGIN, abs=1e-4), ext
        np.testing.assert_allclose(w.direction, DIRECTION, atol=1e-5, err_msg=ext)
        if ext == ".nrrd":
            a = brickcast.render(v, "bone", brickcast.Camera(azimuth=25), size=(32, 32))
            b = brickcast.render(w, "bone", brickcast.Camera(azimuth=25), size=(32, 32))
            np.testing.assert_array_equal(a, b)


# --- nibabel --------------------------------------------------------------------------------------


def _nifti(tmp_path):
    nib = pytest.importorskip("nibabel")
    hu = hu_zyx()
    ras = np.eye(4)
    # LPS geometry -> RAS affine: negate the x and y rows.
    ras[:3, :3] = np.diag([-1.0, -1.0, 1.0]) @ DIRECTION @ np.diag(SPACING)
    ras[:3, 3] = np.diag([-1.0, -1.0, 1.0]) @ np.array(ORIGIN)
    img = nib.Nifti1Image(np.asfortranarray(hu.T), ras)  # nibabel's [x, y, z], Fortran order
    img.set_sform(ras, code=1)
    img.set_qform(ras, code=1)
    path = tmp_path / "ct.nii"
    nib.save(img, str(path))
    return nib, hu, img, path


def test_nibabel_geometry_carries_over(tmp_path):
    nib, hu, img, path = _nifti(tmp_path)
    v = brickcast.from_nibabel(nib.load(str(path)))
    np.testing.assert_array_equal(v.array, hu)
    assert v.spacing == pytest.approx(SPACING, abs=1e-6) and v.origin == pytest.approx(ORIGIN, abs=1e-5)
    np.testing.assert_allclose(v.direction, DIRECTION, atol=1e-6)
    # brickcast's own NIfTI loader reads the file to the same volume and pixels.
    w = brickcast.load(path)
    np.testing.assert_array_equal(w.array, hu)
    assert w.spacing == pytest.approx(v.spacing, abs=1e-6) and w.origin == pytest.approx(v.origin, abs=1e-5)
    np.testing.assert_allclose(w.direction, v.direction, atol=1e-6)
    cam = brickcast.Camera(azimuth=-30, elevation=10)
    np.testing.assert_array_equal(brickcast.render(v, None, cam, size=(32, 32)), brickcast.render(w, None, cam, size=(32, 32)))


def test_nibabel_and_simpleitk_agree(tmp_path):
    nib, hu, img, path = _nifti(tmp_path)
    sitk = pytest.importorskip("SimpleITK")
    a = brickcast.from_nibabel(nib.load(str(path)))
    b = brickcast.from_simpleitk(sitk.ReadImage(str(path)))
    np.testing.assert_array_equal(a.array, b.array)
    np.testing.assert_allclose(a.affine, b.affine, atol=1e-5)


def test_nibabel_4d_needs_a_frame(tmp_path):
    nib = pytest.importorskip("nibabel")
    data = np.zeros((4, 5, 6, 3), dtype=np.int16)
    data[..., 2] = 7
    img = nib.Nifti1Image(data, np.eye(4))
    with pytest.raises(ValueError, match="frame"):
        brickcast.from_nibabel(img)
    v = brickcast.from_nibabel(img, frame=2)
    assert v.dims == (4, 5, 6) and v.value_range == (7.0, 7.0)


def test_affine_ras_is_nibabels_affine(tmp_path):
    nib, hu, img, path = _nifti(tmp_path)
    np.testing.assert_allclose(brickcast.load(path).affine_ras, nib.load(str(path)).affine, atol=1e-5)
    np.testing.assert_allclose(brickcast.from_nibabel(nib.load(str(path))).affine_ras, nib.load(str(path)).affine, atol=1e-5)


def _disagreeing_nifti(tmp_path, sform_code):
    """A NIfTI file whose sform (``sform_code``) and qform (code 1) place it differently."""
    nib = pytest.importorskip("nibabel")
    hu = hu_zyx()
    qform = np.eye(4)
    qform[:3, :3] = np.diag([-1.0, -1.0, 1.0]) @ DIRECTION @ np.diag(SPACING)
    qform[:3, 3] = [20.0, 25.0, 30.0]
    sform = qform.copy()
    c, s = np.cos(np.radians(-35)), np.sin(np.radians(-35))
    sform[:3, :3] = np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) @ qform[:3, :3]  # tilted about x
    sform[:3, 3] = [-5.0, 40.0, 12.0]
    img = nib.Nifti1Image(np.asfortranarray(hu.T), None)
    img.set_qform(qform, code=1)
    img.set_sform(sform, code=sform_code)
    path = tmp_path / f"disagree{sform_code}.nii.gz"
    nib.save(img, str(path))
    return nib, hu, path


@pytest.mark.parametrize("sform_code", [1, 2, 4])
def test_sform_or_qform_as_simpleitk_and_as_nibabel(tmp_path, sform_code):
    """The default (ITK's rule) places the file where SimpleITK does; nifti_transform="nibabel" where nibabel does."""
    nib, hu, path = _disagreeing_nifti(tmp_path, sform_code)
    sitk = pytest.importorskip("SimpleITK")
    ref = sitk.ReadImage(str(path))
    itk = brickcast.load(path)
    np.testing.assert_array_equal(itk.array, hu)
    assert itk.origin == pytest.approx(ref.GetOrigin(), abs=1e-4)
    assert itk.spacing == pytest.approx(ref.GetSpacing(), abs=1e-5)
    np.testing.assert_allclose(itk.direction, np.array(ref.GetDirection()).reshape(3, 3), atol=1e-5)
    nibabel = brickcast.load(path, nifti_transform="nibabel")
    np.testing.assert_allclose(nibabel.affine_ras, nib.load(str(path)).affine, atol=1e-4)
    # sform_code 1 (scanner): both take the sform; otherwise they differ.
    same = np.allclose(itk.affine, nibabel.affine, atol=1e-4)
    assert same == (sform_code == 1)
    with pytest.raises(ValueError, match="itk, nibabel"):
        brickcast.load(path, nifti_transform="fsl")


# --- examples -------------------------------------------------------------------------------------


def run_example(name, cwd, *args, env=None, prefix=()):
    r = subprocess.run(
        [*prefix, sys.executable, str(EXAMPLES / name), "--small", *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, **(env or {})},
    )
    assert r.returncode == 0, f"{name} failed:\n{r.stdout}\n{r.stderr}"
    return r.stdout


def test_example_numpy_basics(tmp_path):
    run_example("01_numpy_basics.py", tmp_path, "--out", tmp_path)
    for k in ("bone", "mip", "lungs"):
        im = read_png(tmp_path / f"numpy-{k}.png")
        assert im.shape == (48, 48, 4) and im[..., :3].max() > 0


def test_example_simpleitk(tmp_path):
    pytest.importorskip("SimpleITK")
    run_example("02_simpleitk.py", tmp_path, "--out", tmp_path)
    assert read_png(tmp_path / "simpleitk.png")[..., :3].max() > 0


def test_example_turntable_gif(tmp_path):
    iio = pytest.importorskip("imageio.v3")
    pytest.importorskip("PIL")
    out = run_example("03_turntable_gif.py", tmp_path, "--out", tmp_path)
    frames = iio.imread(tmp_path / "turntable.gif")
    assert frames.shape[0] == 4 and frames.shape[1:3] == (48, 48), out


def test_example_jupyter(tmp_path):
    pytest.importorskip("IPython")
    run_example("04_jupyter.py", tmp_path)
    assert read_png(tmp_path / "jupyter.png").shape[:2] == (48, 48)


def test_jupyter_shows_a_volume_as_png():
    # IPython's own PNG formatter, as a notebook cell ending in `vol` uses it.
    formatters = pytest.importorskip("IPython.core.formatters")
    vol = brickcast.phantom((24, 24, 24))
    data = formatters.PNGFormatter()(vol)
    assert data is not None and data[:8] == b"\x89PNG\r\n\x1a\n"


def _load_example(name):
    spec = importlib.util.spec_from_file_location(name.replace(".py", ""), EXAMPLES / name)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_example_napari_feeder_without_napari():
    """The napari example's renderer/orbit logic, which needs no napari."""
    mod = _load_example("05_napari.py")
    f = mod.OrbitFeeder(brickcast.phantom((24, 24, 24)), size=(32, 32))
    a = f.frame()
    f.drag(10, 30)
    assert f.camera.azimuth == -15 and f.camera.elevation == 20
    assert (f.frame() != a).any()
    assert f.renderer.stats()["brickings"] == 1


def test_example_napari_headless(tmp_path):
    """A real (hidden) napari viewer: needs OpenGL, so an X display or Xvfb (Qt's offscreen platform has no GL)."""
    pytest.importorskip("napari")
    if os.environ.get("DISPLAY"):
        prefix = ()
    elif shutil.which("xvfb-run"):
        prefix = ("xvfb-run", "-a")
    else:
        pytest.skip("napari needs a display: install xvfb (run-tests.sh does with BRICKCAST_TEST_NAPARI=1)")
    out = run_example("05_napari.py", tmp_path, "--screenshot", tmp_path / "napari.png", prefix=prefix)
    assert "napari layer fed by brickcast: (48, 48, 4)" in out
    assert read_png(tmp_path / "napari.png").shape[2] in (3, 4)
