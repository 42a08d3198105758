"""How many copies does Volume(array) make? Peak RSS and tracemalloc while building one.

    python bench/memory.py [--size 512] [--kinds int16-C,int16-F,float32-C,uint8-C]

For each kind: the input array is made first (not counted); then the peak
resident size (VmHWM, reset through /proc/self/clear_refs) and the peak of
Python-side allocations (tracemalloc: numpy's buffers are traced, Rust's are
not) are taken while `brickcast.Volume(array)` runs, and while a Renderer
bricks it. One copy = the 2-byte stored samples, `Volume.nbytes`.
"""

import argparse
import time
import tracemalloc
from pathlib import Path

import numpy as np

import brickcast


def status(field):
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024.0


def reset_peak():
    Path("/proc/self/clear_refs").write_text("5")


def measure(what, fn):
    reset_peak()
    rss0 = status("VmRSS")
    tracemalloc.start()
    t = time.perf_counter()
    out = fn()
    dt = time.perf_counter() - t
    _, py_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return out, status("VmHWM") - rss0, py_peak / 2**20, dt


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--kinds", default="int16-C,int16-F,float32-C,uint8-C")
    a = ap.parse_args()
    n = a.size
    print(f"array {n}x{n}x{n}; MiB = 2^20 bytes; 'copies' = peak RSS growth / Volume.nbytes")
    print(f"{'input':10} {'in MiB':>7} {'stored MiB':>10} {'peak RSS +MiB':>13} {'copies':>6} {'py peak MiB':>11} {'s':>6}")
    for kind in a.kinds.split(","):
        dtype, order = kind.split("-")
        arr = np.empty((n, n, n), dtype=dtype, order=order)
        arr[...] = (np.arange(n, dtype=np.int32) % 200).astype(dtype)[:, None, None]
        vol, peak, py_peak, dt = measure(kind, lambda: brickcast.Volume(arr))
        stored = vol.nbytes / 2**20
        print(f"{kind:10} {arr.nbytes / 2**20:7.0f} {stored:10.0f} {peak:13.1f} {peak / stored:6.2f} {py_peak:11.2f} {dt:6.2f}")
        if kind == "int16-C":
            r = brickcast.Renderer()
            _, peak, _, dt = measure("brick", lambda: r.render(vol, size=(8, 8)))
            held = r.stats()["layout_bytes"] / 2**20
            print(f"{'  bricking':10} {'':7} {held:10.0f} {peak:13.1f} {peak / stored:6.2f} {'':11} {dt:6.2f}   (Renderer's bricked copy incl. padding)")
            del r
        del vol, arr


if __name__ == "__main__":
    main()
