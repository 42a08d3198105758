"""Expected values for crates/io/tests/it/dicom.rs, from pydicom 3.0.2 + numpy.

Usage: python3 pydicom_expected.py DIR   (DIR = data/lidc-idri-0001)
Sorts slices by ImagePositionPatient . (row x col) and prints geometry and HU
at a few voxels (i = column, j = row, k = sorted slice index).
"""
import sys, glob, os
import numpy as np
import pydicom
from pydicom.pixels import apply_modality_lut

d = sys.argv[1]
ds = [pydicom.dcmread(f) for f in sorted(glob.glob(os.path.join(d, "**", "*.dcm"), recursive=True))]
iop = np.array(ds[0].ImageOrientationPatient, float)
n = np.cross(iop[:3], iop[3:])
ds.sort(key=lambda s: float(np.dot(np.array(s.ImagePositionPatient, float), n)))
pos = np.array([s.ImagePositionPatient for s in ds], float)
print("count", len(ds), "rows", ds[0].Rows, "cols", ds[0].Columns)
print("PixelSpacing", list(ds[0].PixelSpacing), "SliceThickness", ds[0].SliceThickness)
print("IOP", list(iop))
print("first IPP", list(pos[0]), "last IPP", list(pos[-1]))
steps = np.diff(pos @ n)
print("step mean %.6f min %.6f max %.6f" % (steps.mean(), steps.min(), steps.max()))
print("slope", ds[0].RescaleSlope, "intercept", ds[0].RescaleIntercept,
      "bits", ds[0].BitsAllocated, ds[0].BitsStored, ds[0].HighBit, ds[0].PixelRepresentation,
      ds[0].PhotometricInterpretation, ds[0].file_meta.TransferSyntaxUID)
print("InstanceNumber first/last", ds[0].InstanceNumber, ds[-1].InstanceNumber)
vol = np.stack([apply_modality_lut(s.pixel_array, s) for s in ds])  # [k, j, i]
print("HU min", vol.min(), "max", vol.max(), "mean %.6f" % vol.mean(), "sum", int(vol.astype(np.int64).sum()))
for (i, j, k) in [(0, 0, 0), (256, 256, 66), (100, 300, 10), (511, 511, 132), (256, 400, 100), (300, 150, 0), (256, 64, 66), (224, 384, 66), (17, 333, 120)]:
    print("HU[i=%d,j=%d,k=%d] = %d" % (i, j, k, vol[k, j, i]))
print("per-slice sums first 3", [int(vol[k].astype(np.int64).sum()) for k in range(3)])
