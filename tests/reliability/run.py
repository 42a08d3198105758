#!/usr/bin/env python3
"""Reliability suite (issue 14): mutated real files through the real binary.

Seeds are the sample files of scripts/fetch-sample-data.sh (the gzip NRRD
CTChest4, three LIDC-IDRI-0001 DICOM slices as a folder, pydicom's test files
of several transfer syntaxes) plus small NIfTI, MetaImage, detached-NRRD and
raw files written here from a phantom, and a `.vti` converted from it. Each
seed is mutated three ways: bit flips, truncation at many offsets (dense in
the header, spread over the data), and lying lengths and sizes (numbers in
text headers replaced, binary words overwritten with huge, zero and negative
values). `brickcast info` and `brickcast render` run on every mutant under an
address-space limit (`ulimit -v`) and a timeout.

Outcomes are counted per format: ok (exit 0), error (a clean one-line
`error:` and exit 1), and the failures: panic, abort (killed by a signal,
including a failed allocation's SIGABRT), oom (`memory allocation of`),
hang (timeout), other (any other exit). Any failure fails the run (exit 1)
and is listed with the command and the mutant kept under --keep.

Usage: tests/reliability/run.py [--binary PATH] [--per-seed N] [--seed S]
       [--timeout SECONDS] [--mem-mib MIB] [--data DIR] [--keep DIR]
"""
import argparse
import gzip
import os
import random
import re
import resource
import shutil
import struct
import subprocess
import sys
import tempfile
from collections import Counter, defaultdict

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, "..", ".."))
FAILURES = ("panic", "abort", "oom", "hang", "other")


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(REPO, "target"))
    p.add_argument("--binary", default=os.path.join(target, "release", "brickcast"))
    p.add_argument("--per-seed", type=int, default=30, help="mutants per seed and mutation kind")
    p.add_argument("--seed", type=int, default=14)
    p.add_argument("--timeout", type=float, default=30.0, help="seconds per command")
    p.add_argument("--mem-mib", type=int, default=4096, help="address-space limit per command (ulimit -v)")
    p.add_argument("--data", default=os.path.join(REPO, "data"))
    p.add_argument("--keep", default=None, help="copy failing mutants here")
    return p.parse_args()


# ---- seeds ---------------------------------------------------------------


def phantom(binary, work, size="20,18,12"):
    """A raw-encoded attached NRRD from the built-in phantom, and its voxels."""
    path = os.path.join(work, "phantom.nrrd")
    subprocess.run([binary, "phantom", "--size", size, "-o", path], check=True, capture_output=True)
    blob = open(path, "rb").read()
    header, _, voxels = blob.partition(b"\n\n")
    if b"encoding: gzip" in header:
        voxels = gzip.decompress(voxels)
    dims = [int(x) for x in re.search(rb"sizes: (\d+) (\d+) (\d+)", header).groups()]
    return path, dims, voxels


def write_seeds(binary, data, work):
    """(format, path, extra args) of every seed; the mutated file is `path`
    (for a folder seed, one file inside it)."""
    seeds = []
    nrrd, dims, voxels = phantom(binary, work)
    seeds.append(("nrrd", nrrd, []))
    x, y, z = dims
    # Detached NRRD: the header is mutated, the data file stays sound.
    raw = os.path.join(work, "detached.raw")
    open(raw, "wb").write(voxels)
    nhdr = os.path.join(work, "detached.nhdr")
    open(nhdr, "w").write(
        f"NRRD0004\ntype: short\ndimension: 3\nsizes: {x} {y} {z}\nspacings: 1 1 2\n"
        "encoding: raw\nendian: little\ndata file: detached.raw\n"
    )
    seeds.append(("nrrd-detached", nhdr, []))
    # Raw with flags.
    seeds.append(("raw", raw, ["--raw-dims", f"{x},{y},{z}", "--raw-type", "int16"]))
    # NIfTI-1 single file, plain and gzip.
    hdr = bytearray(348)
    struct.pack_into("<i", hdr, 0, 348)
    struct.pack_into("<8h", hdr, 40, 3, x, y, z, 1, 1, 1, 1)
    struct.pack_into("<hh", hdr, 70, 4, 16)  # datatype int16, bitpix
    struct.pack_into("<8f", hdr, 76, 1, 1, 1, 2, 1, 1, 1, 1)
    struct.pack_into("<f", hdr, 108, 352.0)  # vox_offset
    struct.pack_into("<f", hdr, 112, 1.0)  # scl_slope
    struct.pack_into("<h", hdr, 252, 1)  # qform_code
    hdr[344:348] = b"n+1\0"
    nii = bytes(hdr) + b"\0" * 4 + voxels
    open(os.path.join(work, "seed.nii"), "wb").write(nii)
    seeds.append(("nifti", os.path.join(work, "seed.nii"), []))
    with gzip.open(os.path.join(work, "seed.nii.gz"), "wb") as f:
        f.write(nii)
    seeds.append(("nifti-gz", os.path.join(work, "seed.nii.gz"), []))
    # MetaImage: attached (.mha) and detached (.mhd + raw).
    mhd_fields = (
        f"ObjectType = Image\nNDims = 3\nDimSize = {x} {y} {z}\nElementSpacing = 1 1 2\n"
        "ElementType = MET_SHORT\nBinaryData = True\nBinaryDataByteOrderMSB = False\n"
    )
    open(os.path.join(work, "seed.mha"), "wb").write((mhd_fields + "ElementDataFile = LOCAL\n").encode() + voxels)
    seeds.append(("metaimage", os.path.join(work, "seed.mha"), []))
    open(os.path.join(work, "seed.mhd"), "w").write(mhd_fields + "ElementDataFile = detached.raw\n")
    seeds.append(("metaimage-detached", os.path.join(work, "seed.mhd"), []))
    # VTK ImageData as brickcast writes it (appended raw, zlib blocks, UInt64 headers).
    vti = os.path.join(work, "seed.vti")
    subprocess.run([binary, "convert", nrrd, "-o", vti], check=True, capture_output=True)
    seeds.append(("vti", vti, []))
    # Real files from the data script.
    ct = os.path.join(data, "CTChest4.nrrd")
    if os.path.isfile(ct):
        seeds.append(("nrrd-gzip", ct, []))
    lidc = os.path.join(data, "lidc-idri-0001")
    if os.path.isdir(lidc):
        folder = os.path.join(work, "lidc3")
        os.makedirs(folder, exist_ok=True)
        for n in sorted(f for f in os.listdir(lidc) if f.endswith(".dcm"))[60:63]:
            shutil.copy(os.path.join(lidc, n), folder)
        seeds.append(("dicom-series", os.path.join(folder, sorted(os.listdir(folder))[1]), ["@folder"]))
    pyd = os.path.join(data, "pydicom-test-files")
    for n in ["CT_small.dcm", "MR_small_RLE.dcm", "JPEG2000.dcm", "MR_small_bigendian.dcm", "image_dfl.dcm"]:
        if os.path.isfile(os.path.join(pyd, n)):
            seeds.append(("dicom-file", os.path.join(pyd, n), []))
    return seeds


# ---- mutations -----------------------------------------------------------


def header_len(blob):
    """Bytes of the header (text formats: up to the blank line or the data)."""
    for sep in (b"\n\n", b"ElementDataFile = LOCAL\n", b"<AppendedData encoding=\"raw\">\n   _"):
        i = blob.find(sep)
        if 0 <= i < 1 << 16:
            return i + len(sep)
    return min(len(blob), 1024)


def bit_flips(blob, rng):
    b = bytearray(blob)
    hl = header_len(blob)
    for _ in range(rng.randint(1, 8)):
        # Most flips in the header, where they change meaning.
        i = rng.randrange(hl) if rng.random() < 0.7 else rng.randrange(len(b))
        b[i] ^= 1 << rng.randrange(8)
    return bytes(b)


def truncation(blob, rng):
    hl = header_len(blob)
    n = rng.randrange(hl + 1) if rng.random() < 0.5 else rng.randrange(len(blob))
    return blob[:n]


LIES = [b"0", b"-1", b"1", b"65535", b"4294967295", b"18446744073709551615", b"99999999999", b"1e300", b"nan", b"-0"]


def lying_lengths(blob, rng):
    hl = header_len(blob)
    head = blob[:hl]
    if head.isascii() and b"\n" in head and rng.random() < 0.8:
        nums = [m for m in re.finditer(rb"-?\d+(\.\d+)?", head)]
        if nums:
            m = rng.choice(nums)
            return blob[: m.start()] + rng.choice(LIES) + blob[m.end() :]
    # Binary: overwrite an aligned word with a lying value.
    b = bytearray(blob)
    word = rng.choice([b"\xff\xff\xff\xff", b"\xff\xff\xff\x7f", b"\0\0\0\0", b"\0\0\0\x80", b"\xff\xff\0\0"])
    i = rng.randrange(0, max(1, min(hl, len(b)) - 4)) & ~1
    b[i : i + 4] = word
    return bytes(b)


MUTATIONS = {"bitflip": bit_flips, "truncate": truncation, "lie": lying_lengths}


# ---- running -------------------------------------------------------------


def limit(mib):
    def set_limits():
        resource.setrlimit(resource.RLIMIT_AS, (mib << 20, mib << 20))
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))

    return set_limits


def classify(proc):
    err = proc.stderr.decode("utf-8", "replace")
    if "memory allocation of" in err:
        return "oom"
    if "panicked" in err or proc.returncode == 101:
        return "panic"
    if proc.returncode < 0:
        return "abort"
    if proc.returncode == 0:
        return "ok"
    if proc.returncode == 1 and err.startswith("error: ") and len(err.strip().splitlines()) <= 3:
        return "error"
    return "other"


def run(cmd, args):
    try:
        proc = subprocess.run(cmd, capture_output=True, timeout=args.timeout, preexec_fn=limit(args.mem_mib))
    except subprocess.TimeoutExpired:
        return "hang", ""
    return classify(proc), proc.stderr.decode("utf-8", "replace")[-400:]


def main():
    args = parse_args()
    if not os.access(args.binary, os.X_OK):
        sys.exit(f"error: no brickcast binary at {args.binary} (build it, or pass --binary)")
    rng = random.Random(args.seed)
    counts = defaultdict(Counter)
    failures = []
    with tempfile.TemporaryDirectory(prefix="brickcast-reliability-") as work:
        seeds = write_seeds(args.binary, args.data, work)
        out_png = os.path.join(work, "out.png")
        for fmt, path, extra in seeds:
            original = open(path, "rb").read()
            name = os.path.basename(path)
            folder = extra == ["@folder"]
            # A folder seed is mutated in place (restored below); a file seed
            # beside the generated seeds, so detached data files resolve.
            target = path if folder else os.path.join(work, "mutant-" + name)
            inp = os.path.dirname(path) if folder else target
            flags = [] if folder else extra
            for kind, mutate in MUTATIONS.items():
                for _ in range(args.per_seed):
                    blob = mutate(original, rng)
                    open(target, "wb").write(blob)
                    for cmd in (
                        [args.binary, "info", inp] + flags,
                        [args.binary, "render", inp, "--size", "24x24", "-o", out_png] + flags,
                    ):
                        outcome, err = run(cmd, args)
                        counts[fmt][outcome] += 1
                        if outcome in FAILURES:
                            kept = None
                            if args.keep:
                                os.makedirs(args.keep, exist_ok=True)
                                kept = os.path.join(args.keep, f"{len(failures)}-{kind}-{name}")
                                open(kept, "wb").write(blob)
                            failures.append((fmt, kind, outcome, " ".join(cmd[1:3]), kept, err))
            if folder:
                open(path, "wb").write(original)
    print(f"{'format':20} " + " ".join(f"{k:>6}" for k in ("ok", "error") + FAILURES))
    total = Counter()
    for fmt, c in counts.items():
        total.update(c)
        print(f"{fmt:20} " + " ".join(f"{c[k]:>6}" for k in ("ok", "error") + FAILURES))
    print(f"{'total':20} " + " ".join(f"{total[k]:>6}" for k in ("ok", "error") + FAILURES))
    for fmt, kind, outcome, cmd, kept, err in failures:
        print(f"FAIL {outcome}: {fmt} {kind}: brickcast {cmd} (mutant: {kept or 'pass --keep DIR'})\n  {err.strip()}")
    if failures:
        sys.exit(1)
    print(f"reliability: {sum(total.values())} runs, no panic, hang, abort or OOM")


if __name__ == "__main__":
    main()
