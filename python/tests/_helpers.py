"""Test helpers: a small PNG decoder, a NRRD writer, the CLI, memory readings.

Pure Python + numpy, so the core tests need nothing else installed.
"""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import zlib
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]


def read_png(path) -> np.ndarray:
    """Decodes an 8-bit RGB or RGBA, non-interlaced PNG to (height, width, channels) uint8."""
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, ihdr = 8, [], None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        pos += 12 + length
        if kind == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
    width, height, depth, color, _, _, interlace = ihdr
    assert depth == 8 and interlace == 0 and color in (2, 6), f"unsupported PNG {ihdr}"
    bpp = 3 if color == 2 else 4
    raw = zlib.decompress(b"".join(idat))
    stride = width * bpp
    out = np.zeros((height, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.int32)
    for y in range(height):
        f = raw[y * (stride + 1)]
        line = np.frombuffer(raw, dtype=np.uint8, count=stride, offset=y * (stride + 1) + 1).astype(np.int32)
        if f == 0:
            cur = line
        elif f == 2:  # up
            cur = (line + prev) & 0xFF
        elif f == 1:  # sub: a running sum per channel
            cur = (np.cumsum(line.reshape(width, bpp), axis=0) & 0xFF).reshape(stride)
        else:  # average (3) or Paeth (4): sequential along the row
            cur = line.copy()
            for i in range(stride):
                a = int(cur[i - bpp]) if i >= bpp else 0
                b = int(prev[i])
                if f == 3:
                    cur[i] = (cur[i] + ((a + b) >> 1)) & 0xFF
                else:
                    c = int(prev[i - bpp]) if i >= bpp else 0
                    p = a + b - c
                    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                    pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                    cur[i] = (cur[i] + pred) & 0xFF
        out[y] = cur
        prev = cur
    return out.reshape(height, width, bpp)


_NRRD_TYPES = {
    "int8": "int8",
    "uint8": "uint8",
    "int16": "short",
    "uint16": "ushort",
    "int32": "int",
    "uint32": "uint",
    "float32": "float",
    "float64": "double",
}


def write_nrrd(path, array_zyx: np.ndarray, spacing=(1, 1, 1), origin=(0, 0, 0), direction=None) -> None:
    """An attached raw NRRD in LPS space from a [z, y, x] array (direction columns = axis directions)."""
    d = np.eye(3) if direction is None else np.asarray(direction, dtype=float).reshape(3, 3)
    a = np.ascontiguousarray(array_zyx)
    cols = [d[:, c] * spacing[c] for c in range(3)]
    vec = lambda v: "(" + ",".join(repr(float(x)) for x in v) + ")"  # noqa: E731
    header = (
        "NRRD0004\n"
        f"type: {_NRRD_TYPES[a.dtype.name]}\n"
        "dimension: 3\n"
        "space: left-posterior-superior\n"
        f"sizes: {a.shape[2]} {a.shape[1]} {a.shape[0]}\n"
        f"space directions: {' '.join(vec(c) for c in cols)}\n"
        "kinds: domain domain domain\n"
        "endian: little\n"
        "encoding: raw\n"
        f"space origin: {vec(origin)}\n\n"
    )
    with open(path, "wb") as f:
        f.write(header.encode())
        f.write(a.astype(a.dtype.newbyteorder("<"), copy=False).tobytes())


def cli_binary() -> str:
    """The release `brickcast` binary: $BRICKCAST_CLI, or built with cargo here."""
    env = os.environ.get("BRICKCAST_CLI")
    if env:
        return env
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    exe = target / "release" / "brickcast"
    if shutil.which("cargo"):
        subprocess.run(["cargo", "build", "--release", "-q", "-p", "brickcast-cli"], cwd=REPO, check=True)
    return str(exe)


def run_cli(*args) -> subprocess.CompletedProcess:
    return subprocess.run([cli_binary(), *map(str, args)], capture_output=True, text=True, check=True)


def rss_mib(field: str = "VmRSS") -> float:
    """Resident (VmRSS) or peak resident (VmHWM) size of this process, MiB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError(f"{field} not in /proc/self/status")


def reset_peak_rss() -> bool:
    """Resets VmHWM to the current RSS (Linux >= 4.0); False where not allowed."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
        return True
    except OSError:
        return False
