"""Coordinates users paste: RAS/LPS crop and clip, affine_ras, VTK/PyVista cameras, name aliases.

The nibabel and SimpleITK comparisons (NIfTI sform/qform) are in test_interop.py.
"""

from __future__ import annotations

import numpy as np
import pytest

import brickcast
from _helpers import read_png, run_cli, write_nrrd
from test_brickcast import DIRECTION, ORIGIN, SPACING, ct_array, ct_volume

SIZE = (40, 36)
FLIP = np.diag([-1.0, -1.0, 1.0, 1.0])  # LPS <-> RAS on homogeneous points


@pytest.fixture(scope="module")
def renderer():
    return brickcast.Renderer()


def _bounds(v: brickcast.Volume):
    """World (LPS) bounds of the voxel centres."""
    n = np.array(v.dims) - 1
    corners = np.array([[i, j, k, 1.0] for i in (0, n[0]) for j in (0, n[1]) for k in (0, n[2])])
    w = (v.affine @ corners.T).T[:, :3]
    return w.min(axis=0), w.max(axis=0)


def _ras_box(lps_box):
    """An LPS box (x0, y0, z0, x1, y1, z1) as 3D Slicer shows it in RAS."""
    x0, y0, z0, x1, y1, z1 = lps_box
    return (-x1, -y1, z0, -x0, -y0, z1)


def test_ras_crop_and_clip_cut_exactly_what_the_lps_ones_cut(renderer, tmp_path):
    v = ct_volume()  # rotated 20° about z, anisotropic, off-origin
    lo, hi = _bounds(v)
    mid = (lo + hi) / 2
    box = (lo[0], mid[1] - 3.0, lo[2] + 2.0, mid[0] + 4.0, hi[1], mid[2] + 6.0)
    cam = brickcast.Camera(azimuth=30, elevation=15)
    whole = renderer.render(v, "bone", cam, size=SIZE)
    lps = renderer.render(v, "bone", cam, size=SIZE, crop=box)
    ras = renderer.render(v, "bone", cam, size=SIZE, crop=_ras_box(box), space="ras")
    assert not np.array_equal(whole, lps), "the crop must cut something away"
    np.testing.assert_array_equal(lps, ras)  # bit for bit
    # The CLI reads the same RAS box to the same pixels.
    nrrd = tmp_path / "ct.nrrd"
    write_nrrd(nrrd, ct_array(), SPACING, ORIGIN, DIRECTION)
    out = tmp_path / "ras.png"
    ras_flag = ",".join(repr(float(c)) for c in _ras_box(box))
    run_cli("render", nrrd, "--size", "40x36", "--preset", "bone", "--azimuth", "30", "--elevation", "15",
            "--space", "ras", f"--crop={ras_flag}", "-o", out)
    np.testing.assert_array_equal(read_png(out), lps[..., :3])
    # Clip plane: point and normal flip.
    plane = (*mid, 0.3, -1.0, 0.2)
    lps = renderer.render(v, "bone", cam, size=SIZE, clip=plane)
    px, py, pz, nx, ny, nz = plane
    ras = renderer.render(v, "bone", cam, size=SIZE, clip=(-px, -py, pz, -nx, -ny, nz), space="ras")
    assert not np.array_equal(whole, lps)
    np.testing.assert_array_equal(lps, ras)
    with pytest.raises(ValueError, match="space"):
        renderer.render(v, size=SIZE, crop=box, space="RAS")
    with pytest.raises(ValueError, match="crop"):
        renderer.render(v, size=SIZE, crop=(1, 0, 0, 0, 1, 1), space="ras")  # x0 > x1 as typed


def test_affine_ras_is_the_lps_affine_with_x_and_y_negated():
    v = ct_volume()
    np.testing.assert_array_equal(v.affine_ras, FLIP @ v.affine)
    # Voxel array[k, j, i] sits at affine_ras @ (i, j, k, 1).
    i, j, k = 3, 5, 7
    lps = np.array(ORIGIN) + DIRECTION @ (np.array(SPACING) * [i, j, k])
    np.testing.assert_allclose(v.affine_ras @ [i, j, k, 1], [-lps[0], -lps[1], lps[2], 1], atol=1e-12)


def _vtk_position(v, azimuth, elevation, distance=500.0):
    """Position, focal point and view-up of VTK's camera turned from brickcast's anterior view."""
    a, e = np.radians(azimuth), np.radians(elevation)
    dop1 = np.array([-np.sin(a), np.cos(a), 0.0])  # azimuth about +z (head)
    dop = dop1 * np.cos(e) - np.array([0, 0, 1.0]) * np.sin(e)  # elevation: camera rises
    up = np.array([0, 0, 1.0]) * np.cos(e) + dop1 * np.sin(e)
    lo, hi = _bounds(v)
    focal = (lo + hi) / 2
    return focal - distance * dop, focal, up


@pytest.mark.parametrize("azimuth,elevation", [(0, 0), (30, 15), (-110, -40)])
def test_camera_by_position_focal_point_view_up_is_the_azimuth_elevation_camera(renderer, azimuth, elevation):
    """Same image within 1/255 on all but 0.5% of the values: the two paths compute the ray
    directions with different rounding (last bits of f64), which can move a ray across a cell
    boundary; the anterior camera (0, 0) is exact."""
    v = ct_volume()
    pos, focal, up = _vtk_position(v, azimuth, elevation)
    a = renderer.render(v, "bone", brickcast.Camera(azimuth=azimuth, elevation=elevation), size=SIZE)
    b = renderer.render(v, "bone", brickcast.Camera(position=pos, focal_point=focal, view_up=up), size=SIZE)
    diff = np.abs(a.astype(int) - b.astype(int))
    assert (diff > 1).mean() < 0.005, f"max {diff.max()}, {(diff > 1).sum()} values off by > 1"
    if (azimuth, elevation) == (0, 0):
        np.testing.assert_array_equal(a, b)
    # The same camera typed in RAS, and as PyVista's camera_position triple (in RAS too).
    flip = np.array([-1.0, -1.0, 1.0])
    ras = brickcast.Camera(position=pos * flip, focal_point=focal * flip, view_up=up * flip, space="ras")
    np.testing.assert_array_equal(renderer.render(v, "bone", ras, size=SIZE), b)
    cpos = [tuple(pos * flip), tuple(focal * flip), tuple(up * flip)]
    np.testing.assert_array_equal(renderer.render(v, "bone", cpos, size=SIZE, space="ras"), b)
    c = brickcast.Camera.from_camera_position(cpos, space="ras")
    np.testing.assert_array_equal(renderer.render(v, "bone", c, size=SIZE), b)
    np.testing.assert_allclose(c.camera_position[0], pos, atol=1e-9)


def test_perspective_camera_by_position_puts_the_eye_there(renderer):
    v = ct_volume()
    _, focal, _ = _vtk_position(v, 0, 0)
    near = brickcast.Camera(position=focal - [0, 60, 0], focal_point=focal, projection="perspective")
    far = brickcast.Camera(position=focal - [0, 90, 0], focal_point=focal, projection="perspective")
    assert not np.array_equal(renderer.render(v, None, near, size=SIZE), renderer.render(v, None, far, size=SIZE))
    # The focal point's distance does not matter in perspective, only the eye and the direction.
    farther_focus = brickcast.Camera(position=focal - [0, 60, 0], focal_point=focal + [0, 40, 0], projection="perspective")
    np.testing.assert_array_equal(renderer.render(v, None, near, size=SIZE), renderer.render(v, None, farther_focus, size=SIZE))


class FakeVtkCamera:
    """What Camera.from_vtk reads of a vtkCamera."""

    def __init__(self, pos, focal, up, parallel=1, angle=30.0):
        self.p, self.f, self.u, self.par, self.angle = pos, focal, up, parallel, angle

    def GetPosition(self):
        return tuple(self.p)

    def GetFocalPoint(self):
        return tuple(self.f)

    def GetViewUp(self):
        return tuple(self.u)

    def GetParallelProjection(self):
        return self.par

    def GetViewAngle(self):
        return self.angle


def test_camera_from_vtk(renderer):
    v = ct_volume()
    pos, focal, up = _vtk_position(v, 30, 15)
    want = renderer.render(v, None, brickcast.Camera(position=pos, focal_point=focal, view_up=up), size=SIZE)
    np.testing.assert_array_equal(renderer.render(v, None, brickcast.Camera.from_vtk(FakeVtkCamera(pos, focal, up)), size=SIZE), want)
    c = brickcast.Camera.from_vtk(FakeVtkCamera(pos, focal, up, parallel=0, angle=40.0))
    assert c.projection == "perspective" and c.view_angle == 40.0
    vtk = pytest.importorskip("vtkmodules.vtkRenderingCore")
    cam = vtk.vtkCamera()
    cam.SetPosition(*pos)
    cam.SetFocalPoint(*focal)
    cam.SetViewUp(*up)
    cam.ParallelProjectionOn()
    np.testing.assert_array_equal(renderer.render(v, None, brickcast.Camera.from_vtk(cam), size=SIZE), want)


def test_bad_cameras_are_clear_errors():
    with pytest.raises(ValueError, match="focal point"):
        brickcast.Camera(position=(1, 2, 3), focal_point=(1, 2, 3))
    with pytest.raises(ValueError, match="parallel"):
        brickcast.Camera(position=(0, 0, 0), focal_point=(0, 0, 5), view_up=(0, 0, 1))
    with pytest.raises(ValueError, match="focal_point"):
        brickcast.Camera(position=(0, 0, 0))
    with pytest.raises(ValueError, match="azimuth"):
        brickcast.Camera(azimuth=10, position=(0, -9, 0), focal_point=(0, 0, 0))
    with pytest.raises(ValueError, match="3 points"):
        brickcast.Camera.from_camera_position([(0, -9, 0), (0, 0, 0)])
    with pytest.raises(ValueError, match="camera"):
        brickcast.render(ct_volume(), None, [(0, -9, 0), (0, 0, 0), (0, 0, 0)], size=SIZE)


def test_orbit_of_a_camera_by_position_turns_about_view_up():
    c = brickcast.Camera(position=(0, -100, 0), focal_point=(0, 0, 0), view_up=(0, 0, 1))
    np.testing.assert_allclose(c.orbited(90).camera_position[0], (100, 0, 0), atol=1e-9)


def test_mode_blending_shading_and_projection_aliases(renderer):
    v = ct_volume()
    mip = renderer.render(v, None, size=SIZE, mode="mip")
    np.testing.assert_array_equal(renderer.render(v, None, size=SIZE, mode="maximum"), mip)
    np.testing.assert_array_equal(renderer.render(v, None, size=SIZE, blending="maximum"), mip)
    np.testing.assert_array_equal(renderer.render(v, None, size=SIZE, mode="mip", blending="maximum"), mip)
    minip = renderer.render(v, None, size=SIZE, mode="minip")
    np.testing.assert_array_equal(renderer.render(v, None, size=SIZE, blending="minimum"), minip)
    flat = renderer.render(v, None, size=SIZE, shading=False)
    np.testing.assert_array_equal(renderer.render(v, None, size=SIZE, shade=False), flat)
    assert not np.array_equal(renderer.render(v, None, size=SIZE), flat)
    with pytest.raises(ValueError, match="disagree"):
        renderer.render(v, size=SIZE, mode="mip", blending="minimum")
    with pytest.raises(ValueError, match="disagree"):
        renderer.render(v, size=SIZE, shading=True, shade=False)
    with pytest.raises(ValueError, match="maximum"):
        renderer.render(v, size=SIZE, blending="xray")
    assert brickcast.Camera(projection="orthographic") == brickcast.Camera(projection="ortho")
