"""A turntable of a CT as an animated GIF (and MP4 when imageio-ffmpeg is installed).

    python 03_turntable_gif.py [VOLUME] [--frames 36] [--small] [--out DIR]

VOLUME is any file brickcast.load reads (default: the built-in phantom).
One Renderer keeps the bricks for every frame; only the camera changes.
"""

import argparse
from pathlib import Path

import imageio.v3 as iio

import brickcast


def turntable(volume, frames, size, tf="bone", elevation=15.0):
    renderer = brickcast.Renderer()
    cam = brickcast.Camera(elevation=elevation)
    for i in range(frames):
        cam.azimuth = 360.0 * i / frames
        yield renderer.render(volume, tf, cam, size=size)[..., :3]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("volume", nargs="?", type=Path)
    ap.add_argument("--frames", type=int, default=36)
    ap.add_argument("--small", action="store_true")
    ap.add_argument("--out", type=Path, default=Path("."))
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    size = (48, 48) if a.small else (384, 384)
    vol = brickcast.load(a.volume) if a.volume else brickcast.phantom((32,) * 3 if a.small else (192,) * 3)

    frames = list(turntable(vol, 4 if a.small else a.frames, size))
    gif = a.out / "turntable.gif"
    iio.imwrite(gif, frames, duration=80, loop=0)
    print("wrote", gif, len(frames), "frames")
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        print("imageio-ffmpeg not installed: no MP4")
    else:
        mp4 = a.out / "turntable.mp4"
        iio.imwrite(mp4, frames, fps=24, codec="libx264", macro_block_size=16)
        print("wrote", mp4)
    return gif


if __name__ == "__main__":
    main()
