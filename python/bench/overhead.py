"""Python overhead per frame versus `brickcast bench` on the same settings.

    python bench/overhead.py [--cli PATH] [--frames 24] [--size 512] [--phantom 256]

Both render the built-in CT phantom (default preset bone) in an orbit of
N frames at azimuth steps of 360°/N after one warm-up frame, with the
detected threads. The CLI reports the median time of `Renderer::render`;
here each `Renderer.render` call is timed from Python (argument parsing,
settings, the frame, 8-bit conversion, the numpy array) and its core frame
time is read from `Renderer.stats()["last_render_ms"]`, so
`wall - core` is the overhead of the bindings themselves, measured in the
same process and frame (robust to a noisy machine), and `wall` vs the
CLI's median compares the two end to end.
"""

import argparse
import json
import os
import platform
import statistics
import subprocess
import time
from pathlib import Path

import brickcast

REPO = Path(__file__).resolve().parents[2]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cli", default=os.environ.get("BRICKCAST_CLI", str(REPO / "target/release/brickcast")))
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--phantom", type=int, default=256)
    a = ap.parse_args()
    n, s = a.phantom, a.size

    cli = subprocess.run(
        [a.cli, "bench", "--json", "--frames", str(a.frames), "--size", f"{s}x{s}", "--phantom-size", f"{n},{n},{n}"],
        capture_output=True,
        text=True,
        check=True,
    )
    cli = json.loads(cli.stdout.strip().splitlines()[-1])

    vol = brickcast.phantom((n, n, n))
    r = brickcast.Renderer()
    r.render(vol, size=(s, s))  # warm-up (and bricking)
    wall, core, convert = [], [], []
    for i in range(a.frames):
        cam = brickcast.Camera(azimuth=360.0 * i / a.frames)
        t = time.perf_counter()
        r.render(vol, None, cam, size=(s, s))
        wall.append((time.perf_counter() - t) * 1e3)
        st = r.stats()
        core.append(st["last_render_ms"])
        convert.append(st["last_convert_ms"])
    over = [w - c for w, c in zip(wall, core)]
    med = statistics.median
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} logical CPUs, load {os.getloadavg()[0]:.2f}")
    print(f"settings: phantom {n}^3, {s}x{s}, bone, {a.frames} frames orbit, threads {r.threads} x smt {r.smt}")
    print(f"CLI bench median            {cli['median_ms']:8.2f} ms/frame")
    print(f"Python render() median      {med(wall):8.2f} ms/frame (core frame {med(core):.2f} ms)")
    print(f"bindings overhead median    {med(over):8.3f} ms/frame (of which 8-bit conversion {med(convert):.3f} ms); max {max(over):.3f}")
    print(f"overhead / frame            {100 * med(over) / med(wall):8.2f} %")


if __name__ == "__main__":
    main()
