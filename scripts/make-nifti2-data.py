#!/usr/bin/env python3
"""Writes NIfTI-2 test volumes into data/nifti2/ with nibabel (Nifti2Image).

For crates/io/tests/it/nifti2.rs. Each volume NAME.* gets NAME.json beside it with
what nibabel reads back: "shape" (x, y, z[, t]), "affine" (the 4x4 RAS affine,
row-major, from nibabel's get_best_affine: the sform if sform_code > 0, else
the qform), "frame" (the 4D volume the values are from) and "values" (the
scaled values of that volume, x fastest).

  int16_scl.nii     int16, scl_slope 1 / scl_inter -1024 (CT HU), sform
  float32.nii       float32, axis-aligned sform
  oblique.nii       int16, oblique rotated anisotropic sform (sform only)
  qform.nii         int16, qform only (sform_code 0), qfac -1
  gz.nii.gz         int16 oblique, gzipped
  pair.hdr/.img     int16, .hdr/.img pair (magic ni2)
  four_d.nii        int16 4D, 3 volumes (values of volume 1)
  lidc2.nii         data/crossformat/lidc.nii (NIfTI-1, SimpleITK) as NIfTI-2,
                    when that file exists (no JSON: the test compares the two)

Self-contained: if nibabel is not importable it makes a venv in
data/.venv-nifti2, installs the pinned packages with pip, and runs itself again
inside it. Idempotent: does nothing when data/nifti2/.complete exists.

Usage: python3 scripts/make-nifti2-data.py [DATA_DIR]
"""
import json
import os
import subprocess
import sys
import venv

PINS = ["nibabel==5.4.2", "numpy==2.4.6"]

here = os.path.dirname(os.path.abspath(__file__))
data = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else os.path.join(here, "..", "data"))
out = os.path.join(data, "nifti2")
done = os.path.join(out, ".complete")

if os.path.exists(done):
    sys.exit(0)

try:
    import nibabel as nib
    import numpy as np
except ImportError:
    env = os.path.join(data, ".venv-nifti2")
    py = os.path.join(env, "bin", "python")
    if os.environ.get("BRICKCAST_NIFTI2_VENV"):
        sys.exit("error: nibabel is still missing inside " + env)
    if not os.path.exists(py):
        venv.create(env, with_pip=True)
    subprocess.check_call([py, "-m", "pip", "install", "--quiet", *PINS])
    os.environ["BRICKCAST_NIFTI2_VENV"] = "1"
    os.execv(py, [py, os.path.abspath(__file__), data])

os.makedirs(out, exist_ok=True)


def rotation(axis, degrees):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    t = np.radians(degrees)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(t) * k + (1 - np.cos(t)) * k @ k


def affine(rot, spacing, origin):
    a = np.eye(4)
    a[:3, :3] = rot @ np.diag(spacing)
    a[:3, 3] = origin
    return a


def record(path, frame=0):
    """Reads `path` back with nibabel and writes what it says to NAME.json."""
    img = nib.load(path)
    assert isinstance(img.header, nib.Nifti2Header), (path, type(img.header))
    vals = np.asarray(img.get_fdata())
    if vals.ndim == 4:
        vals = vals[..., frame]
    name = os.path.basename(path).split(".")[0]
    info = {
        "shape": list(img.shape),
        "affine": [float(v) for v in img.affine.reshape(-1)],
        "frame": frame,
        "sform_code": int(img.header["sform_code"]),
        "qform_code": int(img.header["qform_code"]),
        "values": [float(v) for v in vals.reshape(-1, order="F")],
    }
    with open(os.path.join(out, name + ".json"), "w") as f:
        json.dump(info, f)
    print(name, "sform_code", info["sform_code"], "qform_code", info["qform_code"])
    print(np.array2string(img.affine, precision=6, suppress_small=True))
    return img


shape = (5, 4, 3)
n = int(np.prod(shape))
ramp = np.arange(n, dtype=np.int16).reshape(shape, order="F")
oblique = affine(rotation([1, 2, 3], 25), [0.7, 0.9, 2.5], [-20.5, 30.25, -40.0])

# int16 with scl_slope 1, scl_inter -1024, written header-first so nibabel's
# array writer does not recompute the scaling: stored 0.., values -1024..
hdr = nib.Nifti2Header()
hdr.set_data_shape(shape)
hdr.set_data_dtype(np.int16)
hdr.set_sform(affine(np.eye(3), [0.8, 0.8, 1.25], [-100.0, -120.0, 50.0]), code=1)
hdr.set_qform(None, code=0)
hdr["scl_slope"] = 1.0
hdr["scl_inter"] = -1024.0
hdr.set_xyzt_units("mm")
with open(os.path.join(out, "int16_scl.nii"), "wb") as f:
    hdr.write_to(f)
    f.write(b"\0" * (int(hdr["vox_offset"]) - f.tell()))
    f.write(((ramp * 37) % 3000).tobytes(order="F"))
img = record(os.path.join(out, "int16_scl.nii"))
assert (img.dataobj.slope, img.dataobj.inter) == (1.0, -1024.0), (img.dataobj.slope, img.dataobj.inter)

# float32, axis-aligned.
fl = (ramp.astype(np.float32) * 3.0 - 500.0)
img = nib.Nifti2Image(fl, affine(np.eye(3), [1.5, 0.5, 3.0], [10.0, 20.0, 30.0]))
img.set_data_dtype(np.float32)
nib.save(img, os.path.join(out, "float32.nii"))
record(os.path.join(out, "float32.nii"))

# Oblique sform only.
img = nib.Nifti2Image(ramp - 1000, oblique)
img.set_data_dtype(np.int16)
img.set_qform(None, code=0)
img.set_sform(oblique, code=2)
nib.save(img, os.path.join(out, "oblique.nii"))
record(os.path.join(out, "oblique.nii"))

# qform only, with a left-handed affine (qfac -1).
left = affine(rotation([0, 1, 1], 40) @ np.diag([1, 1, -1]), [0.6, 0.75, 2.0], [5.0, -6.0, 7.0])
img = nib.Nifti2Image(ramp * 2, left)
img.set_data_dtype(np.int16)
img.set_qform(left, code=1)
img.set_sform(None, code=0)
nib.save(img, os.path.join(out, "qform.nii"))
r = record(os.path.join(out, "qform.nii"))
assert r.header["sform_code"] == 0 and r.header["qform_code"] == 1
assert r.header["pixdim"][0] == -1, r.header["pixdim"][0]

# gzip.
img = nib.Nifti2Image(ramp - 1000, oblique)
img.set_data_dtype(np.int16)
nib.save(img, os.path.join(out, "gz.nii.gz"))
record(os.path.join(out, "gz.nii.gz"))

# .hdr/.img pair.
img = nib.Nifti2Pair(ramp + 7, oblique)
img.set_data_dtype(np.int16)
nib.save(img, os.path.join(out, "pair.hdr"))
with open(os.path.join(out, "pair.hdr"), "rb") as f:
    assert f.read(12)[4:12] == b"ni2\0\r\n\x1a\n"
record(os.path.join(out, "pair.hdr"))

# 4D: 3 volumes, volume t = ramp + 100 t.
four = np.stack([ramp + 100 * t for t in range(3)], axis=-1).astype(np.int16)
img = nib.Nifti2Image(four, oblique)
img.set_data_dtype(np.int16)
nib.save(img, os.path.join(out, "four_d.nii"))
record(os.path.join(out, "four_d.nii"), frame=1)

# The LIDC CT (NIfTI-1 from SimpleITK) as NIfTI-2, same voxels and affines.
lidc = os.path.join(data, "crossformat", "lidc.nii")
if os.path.exists(lidc):
    n1 = nib.load(lidc)
    arr = np.asanyarray(n1.dataobj)
    assert arr.dtype == np.int16, arr.dtype
    n2 = nib.Nifti2Image(arr, n1.affine)
    n2.set_data_dtype(np.int16)
    n2.set_qform(n1.get_qform(), code=int(n1.header["qform_code"]))
    n2.set_sform(n1.get_sform(), code=int(n1.header["sform_code"]))
    nib.save(n2, os.path.join(out, "lidc2.nii"))
    print("lidc2", n2.shape, "sform_code", int(n2.header["sform_code"]), "qform_code", int(n2.header["qform_code"]))
else:
    print("note: %s missing, lidc2.nii not written" % lidc)

open(done, "w").close()
