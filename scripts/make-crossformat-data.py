#!/usr/bin/env python3
"""Writes the cross-format test volumes into data/crossformat/ with SimpleITK.

The LIDC-IDRI-0001 series (data/lidc-idri-0001, from scripts/fetch-sample-data.sh)
is read with SimpleITK's DICOM series reader and saved as NIfTI (.nii, .nii.gz,
.hdr/.img), NRRD and MetaImage (.mhd + .raw, .mhd + compressed .zraw, .mha), so
crates/io/tests/it/nifti_mhd.rs can check that every format loads to the same voxels
and geometry as the DICOM series. A small oblique, anisotropic volume (and a 4D
one) is written the same way, with its geometry as SimpleITK reports it in
oblique.json, to pin down the direction conventions (NIfTI RAS vs LPS, MetaImage's
column-major TransformMatrix).

Self-contained: if SimpleITK is not importable, it makes a venv in
data/.venv-crossformat, installs the pinned packages there with pip, and runs
itself again inside it. Idempotent: does nothing when the outputs exist.

Usage: python3 scripts/make-crossformat-data.py [DATA_DIR]
"""
import json
import os
import subprocess
import sys
import venv

PINS = ["SimpleITK==2.5.8", "numpy==2.4.6"]

here = os.path.dirname(os.path.abspath(__file__))
data = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else os.path.join(here, "..", "data"))
out = os.path.join(data, "crossformat")
done = os.path.join(out, ".complete")

if os.path.exists(done):
    sys.exit(0)

try:
    import numpy as np
    import SimpleITK as sitk
except ImportError:
    env = os.path.join(data, ".venv-crossformat")
    py = os.path.join(env, "bin", "python")
    if os.environ.get("BRICKCAST_CROSSFORMAT_VENV"):
        sys.exit("error: SimpleITK is still missing inside " + env)
    if not os.path.exists(py):
        venv.create(env, with_pip=True)
    subprocess.check_call([py, "-m", "pip", "install", "--quiet", *PINS])
    os.environ["BRICKCAST_CROSSFORMAT_VENV"] = "1"
    os.execv(py, [py, os.path.abspath(__file__), data])

os.makedirs(out, exist_ok=True)
series = os.path.join(data, "lidc-idri-0001")
reader = sitk.ImageSeriesReader()
files = reader.GetGDCMSeriesFileNames(series)
if len(files) != 133:
    sys.exit("error: expected 133 slices in %s, found %d (run scripts/fetch-sample-data.sh)" % (series, len(files)))
reader.SetFileNames(files)
ct = reader.Execute()  # HU as int32 (ITK widens for the rescale), LPS geometry
mm = sitk.MinimumMaximumImageFilter()
mm.Execute(ct)
assert -32768 <= mm.GetMinimum() and mm.GetMaximum() <= 32767, (mm.GetMinimum(), mm.GetMaximum())
ct = sitk.Cast(ct, sitk.sitkInt16)  # int16 HU, as a CT is usually saved


def write(img, name, compress=False):
    sitk.WriteImage(img, os.path.join(out, name), useCompression=compress)


write(ct, "lidc.nii")
write(ct, "lidc.nii.gz", True)
write(ct, "lidc.hdr")  # NIfTI pair: lidc.hdr + lidc.img
write(ct, "lidc.nrrd", True)
write(ct, "lidc.mhd")  # + lidc.raw
write(ct, "lidc_z.mhd", True)  # + lidc_z.zraw (zlib)
write(ct, "lidc.mha", True)  # LOCAL, zlib

# A small oblique, anisotropic volume with an asymmetric direction matrix.
arr = (np.arange(5 * 4 * 3, dtype=np.int16).reshape(5, 4, 3) * 7 - 100)  # [k, j, i]
ob = sitk.GetImageFromArray(arr)
ob.SetSpacing((0.7, 1.3, 2.9))
ob.SetOrigin((-12.5, 33.25, 101.0))
c, s = np.cos(np.radians(25.0)), np.sin(np.radians(25.0))
rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
c2, s2 = np.cos(np.radians(-40.0)), np.sin(np.radians(-40.0))
rx = np.array([[1, 0, 0], [0, c2, -s2], [0, s2, c2]])
ob.SetDirection(tuple((rz @ rx).flatten()))  # row-major, columns = axis directions
for name in ["oblique.nii.gz", "oblique.nrrd", "oblique.mhd", "oblique.mha"]:
    write(ob, name, name.endswith(("gz", "mha", "nrrd")))
with open(os.path.join(out, "oblique.json"), "w") as f:
    json.dump(
        {
            "size": ob.GetSize(),
            "spacing": ob.GetSpacing(),
            "origin": ob.GetOrigin(),
            "direction_row_major": ob.GetDirection(),
            "values_i_fastest": arr.flatten().tolist(),
            "world_of_last_voxel": ob.TransformIndexToPhysicalPoint([d - 1 for d in ob.GetSize()]),
        },
        f,
        indent=1,
    )

# 4D: three time points of a small float32 volume.
frames = [sitk.GetImageFromArray((arr.astype(np.float32) + 0.5) * (t + 1)) for t in range(3)]
four = sitk.JoinSeries(frames)
write(four, "four_d.nii.gz", True)
write(four, "four_d.mhd")

open(done, "w").write(" ".join(PINS) + "\n")
print("wrote", out)
