#!/usr/bin/env python3
"""Peak RSS of brickcast per input format (BENCHMARKS.md, "Memory").

Writes the 512³ phantom (`brickcast phantom`, int16 HU) in every format the
loaders read, into a scratch folder (nothing is committed): NRRD raw and
gzip, headerless raw, NIfTI-1 .nii and .nii.gz, MetaImage .mhd + .img,
.mha, and zlib-compressed .mhd + .zraw and .mha, and float32 NRRD (raw and
gzip, the two-pass path). Then runs, for each file, `brickcast render`,
`brickcast bench --frames 2` and (when built) the brickcast-io `load`
example under `/usr/bin/time -v`, and prints one Markdown row per input:
peak RSS (MiB) and wall time.

Standard library only. Usage:

  cargo build --release -p brickcast-cli && cargo build --release -p brickcast-io --example load
  python3 scripts/peak-rss.py [--size N] [--dir SCRATCH] [--bin target/release/brickcast] [--load target/release/examples/load] [EXTRA_INPUT...]

EXTRA_INPUT (e.g. data/lidc-idri-0001) are measured as they are.
"""
import argparse
import array
import gzip
import os
import re
import struct
import subprocess
import sys
import tempfile
import zlib

here = os.path.dirname(os.path.abspath(__file__))
root = os.path.dirname(here)
ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
ap.add_argument("--size", type=int, default=512, help="phantom edge (default 512)")
ap.add_argument("--dir", help="scratch folder for the files (default: a temporary one, removed)")
ap.add_argument("--bin", default=os.path.join(root, "target", "release", "brickcast"))
ap.add_argument("--load", default=os.path.join(root, "target", "release", "examples", "load"))
ap.add_argument("extra", nargs="*")
args = ap.parse_args()


def write_variants(out, size):
    src = os.path.join(out, "phantom.nrrd")
    if not os.path.exists(src):
        subprocess.run([args.bin, "phantom", "-o", src, "--size", f"{size},{size},{size}"], check=True)
    with open(src, "rb") as f:
        blob = f.read()
    end = blob.index(b"\n\n") + 2
    header = blob[:end].decode()
    data = gzip.decompress(blob[end:])
    fields = dict(l.split(": ", 1) for l in header.splitlines()[1:] if ": " in l)
    assert fields["type"] == "short" and fields["endian"] == "little", fields
    sp = [float(v.strip("()").split(",")[i]) for i, v in enumerate(fields["space directions"].split())]

    def w(name, *parts):
        with open(os.path.join(out, name), "wb") as f:
            for p in parts:
                f.write(p)

    raw_hdr = header.replace("encoding: gzip", "encoding: raw")
    w("raw.nrrd", raw_hdr.encode(), data)
    w("gz.nrrd", blob)
    w("vol.raw", data)
    h = bytearray(348)
    struct.pack_into("<i", h, 0, 348)
    struct.pack_into("<8h", h, 40, 3, size, size, size, 1, 1, 1, 1)
    struct.pack_into("<hh", h, 70, 4, 16)
    struct.pack_into("<8f", h, 76, 1.0, *sp, 1, 1, 1, 1)
    struct.pack_into("<fff", h, 108, 352.0, 1.0, 0.0)
    struct.pack_into("<hh", h, 252, 0, 1)
    for row in range(3):
        r = [0.0] * 4
        r[row] = sp[row] * (-1 if row < 2 else 1)
        struct.pack_into("<4f", h, 280 + 16 * row, *r)
    h[344:348] = b"n+1\0"
    nii = bytes(h) + b"\0\0\0\0"
    w("vol.nii", nii, data)
    with gzip.open(os.path.join(out, "vol.nii.gz"), "wb", compresslevel=1) as f:
        f.write(nii)
        f.write(data)

    def mhd(datafile, compressed=None):
        s = "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\n"
        s += f"CompressedData = {'True' if compressed is not None else 'False'}\n"
        if compressed is not None:
            s += f"CompressedDataSize = {len(compressed)}\n"
        s += "TransformMatrix = 1 0 0 0 1 0 0 0 1\nOffset = 0 0 0\n"
        s += f"ElementSpacing = {sp[0]} {sp[1]} {sp[2]}\nDimSize = {size} {size} {size}\n"
        s += f"ElementType = MET_SHORT\nElementDataFile = {datafile}\n"
        return s.encode()

    w("vol.mha", mhd("LOCAL"), data)
    w("vol.mhd", mhd("vol.img"))
    w("vol.img", data)
    z = zlib.compress(data, 1)
    w("zvol.mha", mhd("LOCAL", z), z)
    w("zvol.mhd", mhd("zvol.zraw", z))
    w("zvol.zraw", z)
    del z
    a = array.array("h")
    a.frombytes(data)
    fdata = array.array("f", a).tobytes()
    del a, data
    fhdr = raw_hdr.replace("type: short", "type: float")
    w("f32.nrrd", fhdr.encode(), fdata)
    w("f32gz.nrrd", fhdr.replace("encoding: raw", "encoding: gzip").encode(), gzip.compress(fdata, 1))
    return sp


def peak(cmd):
    """(peak RSS MiB, wall s) of `cmd`, or None if it failed."""
    r = subprocess.run(["/usr/bin/time", "-v", *cmd], capture_output=True, text=True)
    if r.returncode != 0:
        print(f"failed: {' '.join(cmd)}\n{r.stderr[-500:]}", file=sys.stderr)
        return None
    kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", r.stderr).group(1))
    m = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (?:(\d+):)?(\d+):([\d.]+)", r.stderr)
    wall = int(m.group(1) or 0) * 3600 + int(m.group(2)) * 60 + float(m.group(3))
    return kb / 1024, wall


def cell(p):
    return "-" if p is None else f"{p[0]:.1f} ({p[1]:.2f} s)"


def main():
    tmp = None if args.dir else tempfile.TemporaryDirectory(prefix="brickcast-peak-rss-")
    out = args.dir or tmp.name
    os.makedirs(out, exist_ok=True)
    sp = write_variants(out, args.size)
    n = args.size
    raw = ["--raw-dims", f"{n},{n},{n}", "--raw-type", "int16", "--raw-spacing", ",".join(map(str, sp))]
    names = ["gz.nrrd", "raw.nrrd", "vol.raw", "vol.nii", "vol.nii.gz", "vol.mhd", "vol.mha", "zvol.mhd", "zvol.mha", "f32.nrrd", "f32gz.nrrd"]
    inputs = [(os.path.join(out, x), x) for x in names] + [(x, x) for x in args.extra]
    png = os.path.join(out, "out.png")
    print("| input | load MiB (s) | render MiB (s) | bench --frames 2 MiB (s) |")
    print("|---|---|---|---|")
    for path, name in inputs:
        flags = raw if name.endswith(".raw") else []
        load = peak([args.load, path]) if not flags and os.path.exists(args.load) else None
        render = peak([args.bin, "render", path, *flags, "-o", png])
        bench = peak([args.bin, "bench", path, *flags, "--frames", "2"])
        print(f"| {name} | {cell(load)} | {cell(render)} | {cell(bench)} |", flush=True)
    if tmp:
        tmp.cleanup()


main()
