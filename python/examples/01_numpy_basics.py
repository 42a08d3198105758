"""numpy in, numpy out: build a Volume from an array, render it three ways, save PNGs.

    python 01_numpy_basics.py [--small] [--out DIR]

The array is indexed [z, y, x] (the last axis is x), as SimpleITK and a
np.stack of DICOM slices give it; spacing and origin are (x, y, z) in mm.
"""

import argparse
from pathlib import Path

import numpy as np

import brickcast


def synthetic_ct(n: int) -> np.ndarray:
    """A CT-like int16 HU volume [z, y, x]: body, lungs, spine."""
    z, y, x = np.meshgrid(*[np.linspace(-1, 1, n)] * 3, indexing="ij")
    hu = np.full((n, n, n), -1000, dtype=np.int16)
    hu[(x / 0.9) ** 2 + (y / 0.7) ** 2 < 1] = 40  # soft tissue
    for cx in (-0.4, 0.4):
        hu[((x - cx) / 0.3) ** 2 + (y / 0.45) ** 2 + (z / 0.8) ** 2 < 1] = -850  # lungs
    hu[(x**2 + (y - 0.45) ** 2 < 0.01)] = 1100  # spine
    return hu


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--small", action="store_true", help="tiny volume and images (for tests)")
    ap.add_argument("--out", type=Path, default=Path("."), help="output folder")
    a = ap.parse_args(argv)
    n, size = (24, (48, 48)) if a.small else (160, (512, 512))
    a.out.mkdir(parents=True, exist_ok=True)

    ct = brickcast.Volume(synthetic_ct(n), spacing=(1.0, 1.0, 1.5), modality="CT")
    print(ct)
    renderer = brickcast.Renderer()  # keeps the bricks between the three renders

    bone = renderer.render(ct, "bone", brickcast.Camera(azimuth=30, elevation=10), size=size)
    mip = renderer.render(ct, "ct-gray", size=size, mode="mip")
    lung_tf = brickcast.TransferFunction(
        colors=[(-1000, 0, 0, 0), (-850, 0.3, 0.5, 0.9), (0, 0.9, 0.7, 0.6), (1100, 1, 1, 1)],
        opacities=[(-1000, 0.0), (-900, 0.0), (-800, 0.08), (-500, 0.0), (500, 0.0), (1100, 0.8)],
    )
    lungs = renderer.render(ct, lung_tf, brickcast.Camera(elevation=20, zoom=1.3), size=size, background=(1, 1, 1))

    for name, img in [("bone", bone), ("mip", mip), ("lungs", lungs)]:
        brickcast.save_png(a.out / f"numpy-{name}.png", img)
    print("bricked", renderer.stats()["brickings"], "time(s); wrote", ", ".join(f"numpy-{k}.png" for k in ("bone", "mip", "lungs")))
    return bone


if __name__ == "__main__":
    main()
