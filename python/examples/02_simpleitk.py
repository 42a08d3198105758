"""Render a SimpleITK image keeping its geometry (spacing, origin, direction).

    python 02_simpleitk.py [IMAGE] [--small] [--out DIR]

IMAGE is anything SimpleITK reads (.nrrd, .nii.gz, .mha, a DICOM series
folder); without it a tilted, anisotropic image is made from the phantom.
SimpleITK and brickcast both work in LPS millimetres, so the geometry
carries over unchanged; `brickcast.from_simpleitk` reads the pixels through
GetArrayViewFromImage, so brickcast's copy is the only one.
"""

import argparse
from pathlib import Path

import numpy as np
import SimpleITK as sitk

import brickcast


def read(path: Path) -> sitk.Image:
    if path.is_dir():
        reader = sitk.ImageSeriesReader()
        reader.SetFileNames(reader.GetGDCMSeriesFileNames(str(path)))
        return reader.Execute()
    return sitk.ReadImage(str(path))


def tilted_phantom(n: int) -> sitk.Image:
    """The phantom as a SimpleITK image with anisotropic spacing and a 25° tilt about z."""
    hu = brickcast.phantom((n, n, n)).array  # int16 [z, y, x]
    img = sitk.GetImageFromArray(hu)
    img.SetSpacing((0.8, 0.8, 1.6))
    img.SetOrigin((-40.0, -60.0, 100.0))
    c, s = np.cos(np.radians(25)), np.sin(np.radians(25))
    img.SetDirection((c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0))
    return img


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("image", nargs="?", type=Path)
    ap.add_argument("--small", action="store_true")
    ap.add_argument("--out", type=Path, default=Path("."))
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    size = (48, 48) if a.small else (512, 512)

    img = read(a.image) if a.image else tilted_phantom(32 if a.small else 192)
    vol = brickcast.from_simpleitk(img, modality="CT")
    print(vol)
    assert vol.spacing == img.GetSpacing() and vol.origin == img.GetOrigin()
    assert np.allclose(vol.direction.ravel(), img.GetDirection())

    rgba = brickcast.render(vol, camera=brickcast.Camera(azimuth=20, elevation=10), size=size)
    brickcast.save_png(a.out / "simpleitk.png", rgba)
    print("wrote simpleitk.png", rgba.shape)
    return vol, rgba


if __name__ == "__main__":
    main()
