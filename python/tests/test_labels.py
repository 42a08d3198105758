"""brickcast.Labels: label maps from numpy and files, their table, and
`Renderer.render(..., labels=...)` against the CLI and against SimpleITK."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import brickcast
from _helpers import read_png, run_cli, write_nrrd

DATA = Path(__file__).resolve().parents[2] / "data"


@pytest.fixture(scope="module")
def renderer():
    return brickcast.Renderer(threads=2)


def ct_and_labels(shape=(30, 34, 38)):
    """A soft-tissue block (HU) with two labelled boxes and a one-voxel label, on one grid."""
    z, y, x = shape
    ct = np.full(shape, -1000, dtype=np.int16)
    ct[4:-4, 4:-4, 4:-4] = 40
    lab = np.zeros(shape, dtype=np.uint8)
    lab[6:14, 8:20, 6:16] = 1
    lab[16:26, 12:28, 20:32] = 2
    lab[z // 2, y // 2, x // 2] = 9
    return ct, lab


def test_labels_from_numpy_and_their_table():
    ct, lab = ct_and_labels()
    v = brickcast.Volume(ct, spacing=(0.8, 0.9, 1.2))
    labels = brickcast.Labels(lab, like=v)
    assert len(labels) == 3 and labels.layers == 1 and labels.dims == (38, 34, 30)
    assert labels.spacing == pytest.approx((0.8, 0.9, 1.2)) and labels.format == "numpy"
    t = labels.table
    assert sorted(t) == [1, 2, 9] and t[1]["name"] == "label 1" and t[1]["visible"]
    rows = {r["value"]: r for r in labels.info()}
    assert rows[1]["voxels"] == 8 * 12 * 10 and rows[9]["voxels"] == 1
    assert rows[2]["ml"] == pytest.approx(10 * 16 * 12 * 0.8 * 0.9 * 1.2 / 1000)
    # edit() makes a new Labels; the old table is unchanged.
    e = labels.edit({"*": {"opacity": 0.5}, 2: {"name": "liver", "color": (255, 0, 0)}, "label 9": {"visible": False}})
    assert e.table[2]["name"] == "liver" and e.table[2]["color"] == pytest.approx((1, 0, 0))
    assert e.table[1]["opacity"] == 0.5 and not e.table[9]["visible"]
    assert labels.table[2]["name"] == "label 2"
    # Layers: [layer, z, y, x]; bool masks are labels 1.
    two = brickcast.Labels(np.stack([lab, (lab == 2).astype(np.uint8) * 7]), like=v)
    assert two.layers == 2 and sorted(two.table) == [1, 2, 7, 9]
    assert sorted(brickcast.Labels(lab > 0, like=v).table) == [1]


@pytest.mark.parametrize(
    "make,exc,match",
    [
        (lambda lab: lab.astype(np.float32), TypeError, "whole numbers"),
        (lambda lab: lab[0], ValueError, r"\[z, y, x\] or \[layer, z, y, x\]"),
        (lambda lab: lab.astype(np.int32) - 1, ValueError, "0..65535"),
        (lambda lab: lab.astype(np.int32) * 70000, ValueError, "0..65535"),
        (lambda lab: lab[None].repeat(65, axis=0), ValueError, "1 to 64 layers"),
    ],
)
def test_bad_label_arrays_are_clear_errors(make, exc, match):
    _, lab = ct_and_labels((6, 7, 8))
    lab[2, 3, 4] = 1
    with pytest.raises(exc, match=match):
        brickcast.Labels(make(lab))


def test_bad_edits_and_render_arguments_are_clear_errors(renderer):
    ct, lab = ct_and_labels()
    v = brickcast.Volume(ct)
    labels = brickcast.Labels(lab, like=v)
    for edits, match in [
        ({5: {}}, "label 5 is not in the label map"),
        ({"kidney": {}}, "no label is named 'kidney'"),
        ({1: {"opacity": 2}}, "opacity 2 is not in"),
        ({1: {"colour": (1, 0, 0)}}, "unknown field"),
    ]:
        with pytest.raises(ValueError, match=match):
            labels.edit(edits)
    with pytest.raises(TypeError, match="label edits must be a dict"):
        labels.edit([1, 2])
    with pytest.raises(ValueError, match="unknown label mode"):
        renderer.render(v, labels=labels, label_mode="overlay", size=(8, 8))
    with pytest.raises(ValueError, match="composite blend only"):
        renderer.render(v, labels=labels, mode="mip", size=(8, 8))
    with pytest.raises(ValueError, match="give labels= too"):
        renderer.render(v, label_table={1: {"visible": False}}, size=(8, 8))
    with pytest.raises(ValueError, match="like= or spacing"):
        brickcast.Labels(lab, spacing=(1, 1, 1), like=v)
    far = brickcast.Labels(lab, origin=(500.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="does not overlap"):
        renderer.render(v, labels=far, size=(8, 8))


def test_hiding_a_label_removes_its_pixels_and_one_voxel_labels_show(renderer):
    ct, lab = ct_and_labels()
    v = brickcast.Volume(ct)
    labels = brickcast.Labels(lab, like=v, table={9: {"color": (0, 0, 255)}, 1: {"color": (255, 0, 0)}})
    cam = brickcast.Camera(azimuth=0, elevation=0)
    kw = dict(size=(120, 120), label_mode="alone", background="transparent")
    def blue(img):
        rgb = img[..., :3].astype(int)
        return (rgb[..., 2] - np.maximum(rgb[..., 0], rgb[..., 1]) > 40) & (img[..., 3] > 0)

    img = renderer.render(v, None, cam, labels=labels, **kw)
    assert blue(img).any(), "the one-voxel label is drawn"
    hidden = renderer.render(v, None, cam, labels=labels, label_table={9: {"visible": False}}, **kw)
    changed = (img != hidden).any(axis=2)
    assert changed.any() and not (changed & ~_dilate(blue(img))).any(), "only the label's own pixels change"
    assert not blue(hidden).any()


def test_the_label_scene_is_built_once_per_volume_and_map():
    """Frames of the same Volume and Labels reuse the scene (its macro cells
    are a pass over both); edits and views do not rebuild it, another map does."""
    ct, lab = ct_and_labels()
    v = brickcast.Volume(ct)
    labels = brickcast.Labels(lab, like=v)
    r = brickcast.Renderer(threads=1)
    first = r.render(v, None, brickcast.Camera(azimuth=10), labels=labels, size=(24, 24))
    r.render(v, None, brickcast.Camera(azimuth=50), labels=labels, label_table={1: {"visible": False}}, size=(24, 24))
    r.render(v, None, brickcast.Camera(azimuth=10), labels=labels.edit({2: {"opacity": 0.5}}), size=(24, 24))
    assert r.stats()["label_scenes"] == 1
    again = r.render(v, None, brickcast.Camera(azimuth=10), labels=labels, size=(24, 24))
    np.testing.assert_array_equal(first, again)
    r.render(v, None, labels=brickcast.Labels(lab, like=v), size=(24, 24))
    assert r.stats()["label_scenes"] == 2
    r.clear()
    r.render(v, None, labels=labels, size=(24, 24))
    assert r.stats()["label_scenes"] == 3


def test_label_images_do_not_depend_on_the_thread_count():
    ct, lab = ct_and_labels()
    v = brickcast.Volume(ct, spacing=(0.9, 1.0, 1.1))
    labels = brickcast.Labels(lab, like=v)
    cam = brickcast.Camera(azimuth=30, elevation=20)
    one = brickcast.Renderer(threads=1).render(v, "ct-soft-tissue", cam, labels=labels, size=(48, 40))
    two = brickcast.Renderer(threads=2).render(v, "ct-soft-tissue", cam, labels=labels, size=(48, 40))
    np.testing.assert_array_equal(one, two)


def test_cli_identity_labels(tmp_path, renderer):
    """A label NRRD through brickcast.load_labels renders as `brickcast render --labels` does."""
    ct, lab = ct_and_labels()
    spacing, origin = (0.8, 0.9, 1.2), (-10.0, -12.0, 5.0)
    ct_path, lab_path = tmp_path / "ct.nrrd", tmp_path / "labels.nrrd"
    write_nrrd(ct_path, ct, spacing, origin)
    write_nrrd(lab_path, lab, spacing, origin)
    csv = tmp_path / "classes.csv"
    csv.write_text("value,name,r,g,b\n1,spleen,255,128,0\n2,liver,0,200,90\n")
    v = brickcast.load(ct_path)
    labels = brickcast.load_labels(lab_path, colors=[csv])
    assert labels.table[1]["name"] == "spleen" and any("named 2 label(s)" in n for n in labels.notes)
    for mode in ["fused", "alone", "colorize"]:
        out = tmp_path / f"{mode}.png"
        run_cli("render", ct_path, "--labels", lab_path, "--label-colors", csv, "--label-mode", mode,
                "--preset", "ct-soft-tissue", "--azimuth", "25", "--size", "40x36", "-o", out)
        cli = read_png(out)
        py = renderer.render(v, "ct-soft-tissue", brickcast.Camera(azimuth=25), size=(40, 36), labels=labels, label_mode=mode)
        assert cli.max() > 0
        np.testing.assert_array_equal(py[..., :3], cli, err_msg=mode)


def test_slicer_segmentation_loads_with_its_colours():
    seg = DATA / "slicer-seg" / "SegmentationOverlapping.seg.nrrd"
    if not seg.exists():
        pytest.skip(f"{seg} not fetched (scripts/fetch-sample-data.sh)")
    labels = brickcast.load_labels(seg)
    assert labels.layers >= 2 and labels.format == "seg.nrrd"
    names = [r["name"] for r in labels.info()]
    assert len(names) == len(set(names)) >= 2
    assert all(r["voxels"] > 0 for r in labels.info())


# --- against SimpleITK ----------------------------------------------------------------------------


def _rotation(ax, ay, az):
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _world(size, spacing, origin, direction):
    """World (LPS) coordinates of every voxel centre, as [z, y, x, 3] (ITK's index-to-point)."""
    k, j, i = np.meshgrid(*[np.arange(n) for n in size[::-1]], indexing="ij")
    idx = np.stack([i, j, k], axis=-1) * np.asarray(spacing)
    return np.asarray(origin) + idx @ np.asarray(direction).T


def _silhouettes(renderer, v, labels, values):
    cam = brickcast.Camera(azimuth=35, elevation=25)
    out = {}
    for val in values:
        solo = {"*": {"visible": False}, str(val): {"visible": True}}
        img = renderer.render(v, None, cam, size=(96, 96), labels=labels, label_table=solo,
                              label_mode="alone", background="transparent")
        out[val] = img[..., 3] > 0
    return out


def _dilate(m, r=1):
    out = m.copy()
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            out |= np.roll(np.roll(m, dy, axis=0), dx, axis=1)
    return out


def test_a_nifti_mask_on_another_grid_lands_where_simpleitk_resamples_it(tmp_path, renderer):
    """A mask on a grid with other spacing, extent, origin and direction than
    the CT's, written as NIfTI by SimpleITK: its silhouettes equal those of
    SimpleITK's nearest-neighbour resampling of it onto the CT grid, but for
    a rim of a pixel (the two sample the mask at different points). A mask
    shifted by 4 mm fails the same check, so it can fail."""
    sitk = pytest.importorskip("SimpleITK")
    ct_size, ct_spacing, ct_origin = (64, 60, 50), (1.0, 1.1, 1.3), (-32.0, -33.0, -32.0)
    ct = np.full(ct_size[::-1], -1000, dtype=np.int16)
    v = brickcast.Volume(ct, spacing=ct_spacing, origin=ct_origin)

    m_size, m_spacing = (70, 52, 46), (0.85, 1.25, 1.15)
    m_dir = _rotation(0.25, -0.15, 0.4)
    m_origin = tuple(np.array([-28.0, -30.0, -25.0]))

    def mask(shift):
        w = _world(m_size, m_spacing, m_origin, m_dir) - np.asarray(shift)
        lab = np.zeros(m_size[::-1], dtype=np.uint16)
        lab[np.linalg.norm(w - [-6.0, 4.0, 2.0], axis=-1) < 9.0] = 3
        box = (np.abs(w[..., 0] - 12.0) < 5) & (np.abs(w[..., 1] + 10.0) < 7) & (np.abs(w[..., 2] - 8.0) < 4)
        lab[box] = 7
        img = sitk.GetImageFromArray(lab)
        img.SetSpacing(m_spacing)
        img.SetOrigin(m_origin)
        img.SetDirection(tuple(m_dir.ravel()))
        return img

    reference = sitk.Image(ct_size, sitk.sitkUInt16)
    reference.SetSpacing(ct_spacing)
    reference.SetOrigin(ct_origin)
    resampled = sitk.Resample(mask((0, 0, 0)), reference, sitk.Transform(), sitk.sitkNearestNeighbor, 0)
    want = _silhouettes(renderer, v, brickcast.Labels(sitk.GetArrayFromImage(resampled), like=v), [3, 7])

    def disagreement(shift):
        path = tmp_path / f"mask-{shift[0]}.nii.gz"
        sitk.WriteImage(mask(shift), str(path))
        labels = brickcast.load_labels(path)
        assert sorted(labels.table) == [3, 7]
        got = _silhouettes(renderer, v, labels, [3, 7])
        worst = 0.0
        for val in [3, 7]:
            a, b = got[val], want[val]
            assert a.sum() > 100 and b.sum() > 100, "each structure covers pixels"
            outside_rim = (a & ~_dilate(b)) | (b & ~_dilate(a))
            worst = max(worst, outside_rim.sum() / b.sum())
        return worst

    same, shifted = disagreement((0, 0, 0)), disagreement((4.0, 0, 0))
    print(f'disagreement outside the rim: {same:.4f}, shifted 4 mm: {shifted:.4f}')
    assert same < 0.005
    assert shifted > 0.02


def test_a_highdicom_seg_of_real_ct_lands_on_its_voxels(tmp_path, renderer):
    """A DICOM SEG written by highdicom over LIDC-IDRI-0001 (two overlapping
    segments, empty frames omitted as highdicom does): loaded as labels, each
    segment has the mask's voxel count and the same silhouettes as the mask
    handed over as numpy on the CT's grid."""
    hd = pytest.importorskip("highdicom")
    pydicom = pytest.importorskip("pydicom")
    series = DATA / "lidc-idri-0001"
    if not series.exists():
        pytest.skip(f"{series} not fetched (scripts/fetch-sample-data.sh)")
    ct = brickcast.load(series)
    files = [pydicom.dcmread(p) for p in sorted(series.glob("*.dcm"))]
    normal = np.cross(*np.reshape(np.asarray(files[0].ImageOrientationPatient, float), (2, 3)))
    files.sort(key=lambda d: float(np.dot(np.asarray(d.ImagePositionPatient, float), normal)))
    w = _world(ct.dims, ct.spacing, ct.origin, ct.direction)  # [z, y, x, 3]
    centre = w[w.shape[0] // 2, w.shape[1] // 2, w.shape[2] // 2]
    ball = np.linalg.norm(w - centre, axis=-1) < 40.0
    box = (np.abs(w[..., 0] - centre[0] - 30) < 25) & (np.abs(w[..., 1] - centre[1]) < 20) & (np.abs(w[..., 2] - centre[2] + 20) < 30)
    assert (ball & box).any(), "the segments overlap"
    code = hd.sr.CodedConcept("85756007", "SCT", "Tissue")
    descriptions = [
        hd.seg.SegmentDescription(segment_number=n, segment_label=name, segmented_property_category=code,
                                  segmented_property_type=code, algorithm_type="MANUAL",
                                  display_color=hd.color.CIELabColor(*lab))
        for n, name, lab in [(1, "ball", (60.0, 70.0, 50.0)), (2, "box", (50.0, -40.0, -30.0))]
    ]
    seg = hd.seg.Segmentation(
        source_images=files, pixel_array=np.stack([ball, box], axis=-1).astype(np.uint8),
        segmentation_type=hd.seg.SegmentationTypeValues.BINARY, segment_descriptions=descriptions,
        series_instance_uid=hd.UID(), series_number=2, sop_instance_uid=hd.UID(), instance_number=1,
        manufacturer="brickcast tests", manufacturer_model_name="test", software_versions="1", device_serial_number="1",
    )
    path = tmp_path / "seg.dcm"
    seg.save_as(path)
    labels = brickcast.load_labels(path)
    assert labels.format == "DICOM SEG" and labels.layers == 2
    rows = {r["value"]: r for r in labels.info()}
    assert (rows[1]["name"], rows[2]["name"]) == ("ball", "box")
    assert (rows[1]["voxels"], rows[2]["voxels"]) == (ball.sum(), box.sum())
    assert rows[1]["color"][0] > 0.8 and rows[2]["color"][1] > rows[2]["color"][0], "CIELab colours come through"
    mask = brickcast.Labels(np.stack([ball.astype(np.uint8), box.astype(np.uint8) * 2]), like=ct)
    got, want = _silhouettes(renderer, ct, labels, [1, 2]), _silhouettes(renderer, ct, mask, [1, 2])
    for v in [1, 2]:
        assert want[v].sum() > 100
        outside_rim = (got[v] & ~_dilate(want[v])) | (want[v] & ~_dilate(got[v]))
        assert outside_rim.sum() == 0, f"segment {v}: {outside_rim.sum()} pixels off"
