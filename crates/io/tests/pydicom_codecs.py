"""Expected values for the transfer-syntax tests in crates/io/tests/it/dicom.rs.

pydicom 3.0.2 + numpy, with pylibjpeg, pylibjpeg-openjpeg, pylibjpeg-libjpeg
and pyjpegls for the compressed files. Prints, per file: transfer syntax,
the sum of all modality-LUT values, min, max and the value at (row rows//3, col cols//3).

Usage: python3 pydicom_codecs.py data/pydicom-test-files
"""
import sys, os
import numpy as np
import pydicom
from pydicom.pixels import apply_modality_lut

names = ["MR_small.dcm", "MR_small_implicit.dcm", "MR_small_bigendian.dcm", "MR_small_expb.dcm",
         "MR_small_padded.dcm", "MR_small_RLE.dcm", "MR_small_jp2klossless.dcm",
         "MR_small_jpeg_ls_lossless.dcm", "CT_small.dcm", "693_J2KI.dcm", "J2K_pixelrep_mismatch.dcm",
         "JPEGLSNearLossless_08.dcm", "JPEGLSNearLossless_16.dcm", "JPEG2000.dcm", "JPEG-lossy.dcm",
         "JPGExtended.dcm", "image_dfl.dcm", "examples_overlay.dcm"]
for n in names:
    try:
        ds = pydicom.dcmread(os.path.join(sys.argv[1], n))
        a = ds.pixel_array
        if a.ndim == 3:
            a = a[0]
        v = apply_modality_lut(a, ds)
        print("%-32s %-24s bits %s/%s pr %s %s: sum %d min %d max %d v[r/3,c/3] %d shape %s" % (
            n, ds.file_meta.TransferSyntaxUID, ds.BitsAllocated, ds.BitsStored, ds.PixelRepresentation,
            ds.PhotometricInterpretation, int(np.sum(v.astype(np.int64))), v.min(), v.max(), v[a.shape[0] // 3, a.shape[1] // 3], a.shape))
    except Exception as e:
        print("%-32s error %s" % (n, e))
