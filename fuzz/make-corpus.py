#!/usr/bin/env python3
"""Writes the seed corpus of the fuzz targets: fuzz/corpus/<target>/seed-*.

Every seed is a tiny valid file (a 4×3×2 volume, or 2–3 DICOM slices of
4×3 pixels) made here from nothing: no third-party data, no dependencies
beyond the standard library. Each seed starts with the target's mode byte
(see the doc comment of fuzz/fuzz_targets/<target>.rs for what it selects).
Files named crash-* / oom-* / timeout-* in the corpus are regression inputs
found by fuzzing; this script leaves them alone.

Run from anywhere: python3 fuzz/make-corpus.py
"""

import gzip
import pathlib
import struct
import zlib

OUT = pathlib.Path(__file__).resolve().parent / "corpus"

# The volume every format stores: 4 × 3 × 2 int16 CT-like values, i fastest.
DIMS = (4, 3, 2)
VALUES = [-1024 + 97 * n for n in range(DIMS[0] * DIMS[1] * DIMS[2])]


def pack(fmt, values):
    return struct.pack(fmt[0] + fmt[1:] * len(values), *values)


def seeds(target):
    d = OUT / target
    d.mkdir(parents=True, exist_ok=True)
    for old in d.glob("seed-*"):
        old.unlink()
    return d


def save(d, name, mode, body):
    (d / f"seed-{name}").write_bytes(bytes([mode]) + body)


# ---------------------------------------------------------------------------
# NRRD (modes: 0 as given, 1 payload gzipped by the harness, 2 detached)


def nrrd(fields, keyvals=(), version="NRRD0004"):
    lines = [version, "# brickcast fuzz seed"] + [f"{k}: {v}" for k, v in fields]
    lines += [f"{k}:={v}" for k, v in keyvals]
    return ("\n".join(lines) + "\n\n").encode()


def make_nrrd():
    d = seeds("nrrd")
    le16 = pack("<h", VALUES)
    lps = [
        ("space", "left-posterior-superior"),
        ("sizes", "4 3 2"),
        ("space directions", "(0.7,0,0) (0,0.7,0) (0,0,2.5)"),
        ("kinds", "domain domain domain"),
        ("space origin", "(-120.5,-80,33)"),
    ]
    base = [("type", "short"), ("dimension", "3")]
    save(d, "raw-short-lps", 0, nrrd(base + lps + [("endian", "little"), ("encoding", "raw")]) + le16)
    save(
        d,
        "gzip-short-ras",
        0,
        nrrd(
            base
            + [
                ("space", "right-anterior-superior"),
                ("sizes", "4 3 2"),
                ("space directions", "(-0.7,0.1,0) (0,0.7,0) (0,0,2.5)"),
                ("space origin", "(10,20,30)"),
                ("endian", "little"),
                ("encoding", "gzip"),
                ("content", "gzip seed"),
            ]
        )
        + gzip.compress(le16, mtime=0),
    )
    save(d, "gzip-by-harness", 1, nrrd(base + lps + [("endian", "little"), ("encoding", "gzip")]) + le16)
    ascii_f = " ".join(f"{v / 8:g}" for v in VALUES).encode() + b"\n"
    save(
        d,
        "ascii-float-spacings",
        0,
        nrrd([("type", "float"), ("dimension", "3"), ("sizes", "4 3 2"), ("spacings", "1 1 3"), ("encoding", "ascii")], version="NRRD0001")
        + ascii_f,
    )
    u8 = bytes(v % 256 for v in range(24))
    save(
        d,
        "hex-uchar-lineskip",
        0,
        nrrd([("type", "uchar"), ("dimension", "3"), ("sizes", "4 3 2"), ("encoding", "hex"), ("line skip", "1")])
        + b"a line to skip\n"
        + u8.hex().encode()
        + b"\n",
    )
    be16 = pack(">H", [v + 1024 for v in VALUES])
    save(
        d,
        "detached-raw-big-endian-byteskip",
        2,
        nrrd([("type", "ushort"), ("dimension", "3"), ("sizes", "4 3 2"), ("endian", "big"), ("encoding", "raw"), ("byte skip", "-1"), ("data file", "in.raw")])
        + b"junk before the data"
        + be16,
    )
    save(
        d,
        "detached-gzip-int",
        2,
        nrrd([("type", "int"), ("dimension", "3"), ("sizes", "4 3 2"), ("endian", "little"), ("encoding", "gzip"), ("data file", "in.raw.gz")])
        + pack("<i", VALUES),
    )
    save(
        d,
        "4d-leading-singleton-keyvals",
        0,
        nrrd(
            [
                ("type", "ushort"),
                ("dimension", "4"),
                ("space", "left-posterior-superior"),
                ("sizes", "1 4 3 2"),
                ("space directions", "none (1,0,0) (0,1,0) (0,0,1)"),
                ("kinds", "scalar domain domain domain"),
                ("endian", "little"),
                ("encoding", "raw"),
                ("measurement frame", "(1,0,0) (0,1,0) (0,0,1)"),
            ],
            keyvals=[("brickcast_value_scale", "0.5"), ("brickcast_value_offset", "-1024")],
            version="NRRD0005",
        )
        + pack("<H", [v + 1024 for v in VALUES]),
    )
    save(
        d,
        "zlib-wrapped-double",
        0,
        nrrd([("type", "double"), ("dimension", "3"), ("sizes", "4 3 2"), ("endian", "little"), ("encoding", "gz"), ("space", "3D-right-handed")])
        + zlib.compress(pack("<d", [v / 3 for v in VALUES])),
    )


# ---------------------------------------------------------------------------
# NIfTI-1 (modes: 0 .nii, 1 .nii.gz as given, 2 .nii.gz gzipped by the harness, 3 .hdr/.img)


def nifti_header(datatype, bitpix, dims, e="<", magic=b"n+1\0", vox_offset=352.0, slope=0.0, inter=0.0, qform=0, sform=0):
    h = bytearray(348)
    struct.pack_into(e + "i", h, 0, 348)
    struct.pack_into(e + "8h", h, 40, len(dims), *dims, *([1] * (7 - len(dims))))
    struct.pack_into(e + "hh", h, 70, datatype, bitpix)
    struct.pack_into(e + "8f", h, 76, -1.0, 0.7, 0.7, 2.5, 1.0, 1.0, 1.0, 1.0)
    struct.pack_into(e + "3f", h, 108, vox_offset, slope, inter)
    h[123] = 2 | 8  # mm, s
    h[148 : 148 + 10] = b"fuzz seed\0"
    struct.pack_into(e + "hh", h, 252, qform, sform)
    # quatern_b, c, d (a 90° turn about z) and the offset.
    struct.pack_into(e + "6f", h, 256, 0.0, 0.0, 0.70710678, 100.0, 120.0, -30.0)
    struct.pack_into(e + "12f", h, 280, -0.7, 0, 0, 100.0, 0, -0.7, 0, 120.0, 0, 0, 2.5, -30.0)
    h[344:348] = magic
    return bytes(h)


def nifti2_header(datatype, bitpix, dims, e="<", magic=b"n+2\0\r\n\x1a\n", vox_offset=544, slope=1.0, inter=0.0, qform=0, sform=0):
    h = bytearray(540)
    struct.pack_into(e + "i", h, 0, 540)
    h[4:12] = magic
    struct.pack_into(e + "hh", h, 12, datatype, bitpix)
    struct.pack_into(e + "8q", h, 16, len(dims), *dims, *([1] * (7 - len(dims))))
    struct.pack_into(e + "8d", h, 104, -1.0, 0.7, 0.7, 2.5, 1.0, 1.0, 1.0, 1.0)
    struct.pack_into(e + "q2d", h, 168, vox_offset, slope, inter)
    h[240 : 240 + 10] = b"fuzz seed\0"
    struct.pack_into(e + "ii", h, 344, qform, sform)
    struct.pack_into(e + "6d", h, 352, 0.0, 0.0, 0.70710678, 100.0, 120.0, -30.0)
    struct.pack_into(e + "12d", h, 400, -0.7, 0, 0, 100.0, 0, -0.7, 0, 120.0, 0, 0, 2.5, -30.0)
    struct.pack_into(e + "i", h, 500, 2 | 8)
    return bytes(h)


def make_nifti():
    d = seeds("nifti")
    le16 = pack("<h", VALUES)
    single = nifti_header(4, 16, DIMS, slope=1.0, inter=0.0, sform=1) + b"\0" * 4 + le16
    save(d, "int16-sform", 0, single)
    save(d, "int16-sform-gz", 1, gzip.compress(single, mtime=0))
    u8 = bytes(v % 256 for v in range(24))
    save(d, "uint8-qform-gzip-by-harness", 2, nifti_header(2, 8, DIMS, qform=1) + b"\0" * 4 + u8)
    f32 = pack("<f", [v * 0.25 for v in VALUES])
    save(d, "pair-float32-scaled", 3, nifti_header(16, 32, DIMS, magic=b"ni1\0", vox_offset=0.0, slope=2.0, inter=-5.0, qform=2) + f32)
    save(d, "4d-two-frames", 0, nifti_header(4, 16, DIMS + (2,), sform=4) + b"\0" * 4 + le16 + le16[::-1])
    save(d, "big-endian-float64", 0, nifti_header(64, 64, DIMS, e=">", qform=1, sform=1) + b"\0" * 4 + pack(">d", VALUES))
    save(d, "uint16-pixdim-only", 0, nifti_header(512, 16, DIMS) + b"\0" * 4 + pack("<H", [v + 1024 for v in VALUES]))
    save(d, "nifti2-int16-sform", 0, nifti2_header(4, 16, DIMS, sform=1) + b"\0" * 4 + le16)
    save(
        d,
        "nifti2-pair-big-endian-float32",
        3,
        nifti2_header(16, 32, DIMS, e=">", magic=b"ni2\0\r\n\x1a\n", vox_offset=0, qform=1) + pack(">f", [v * 0.25 for v in VALUES]),
    )


# ---------------------------------------------------------------------------
# MetaImage (modes: 0 .mha as given, 1 .mha payload zlib'd by the harness, 2 detached .mhd)


def mhd(fields):
    return "".join(f"{k} = {v}\n" for k, v in fields).encode()


def make_metaimage():
    d = seeds("metaimage")
    le16 = pack("<h", VALUES)
    geo = [
        ("ObjectType", "Image"),
        ("NDims", "3"),
        ("BinaryData", "True"),
        ("BinaryDataByteOrderMSB", "False"),
        ("TransformMatrix", "0 1 0 -1 0 0 0 0 1"),
        ("Offset", "-120.5 -80 33"),
        ("CenterOfRotation", "0 0 0"),
        ("ElementSpacing", "0.7 0.7 2.5"),
        ("DimSize", "4 3 2"),
    ]
    save(d, "mha-short-local", 0, mhd(geo + [("ElementType", "MET_SHORT"), ("ElementDataFile", "LOCAL")]) + le16)
    save(d, "mha-compressed-by-harness", 1, mhd(geo + [("CompressedData", "True"), ("ElementType", "MET_SHORT"), ("ElementDataFile", "LOCAL")]) + le16)
    z = zlib.compress(le16)
    save(
        d,
        "mha-compressed-size",
        0,
        mhd(geo + [("CompressedData", "True"), ("CompressedDataSize", str(len(z))), ("ElementType", "MET_SHORT"), ("ElementDataFile", "LOCAL")]) + z,
    )
    u8 = bytes(v % 256 for v in range(24))
    save(
        d,
        "mhd-uchar-orientation",
        2,
        mhd([("NDims", "3"), ("DimSize", "4 3 2"), ("AnatomicalOrientation", "RAI"), ("ElementType", "MET_UCHAR"), ("ElementDataFile", "in.raw")]) + u8,
    )
    save(
        d,
        "mhd-zraw-float",
        2,
        mhd([("NDims", "3"), ("DimSize", "4 3 2"), ("CompressedData", "True"), ("ElementType", "MET_FLOAT"), ("ElementDataFile", "in.zraw")])
        + pack("<f", [v / 7 for v in VALUES]),
    )
    save(
        d,
        "mhd-headersize-msb",
        2,
        mhd([("NDims", "3"), ("DimSize", "4 3 2"), ("HeaderSize", "-1"), ("ElementByteOrderMSB", "True"), ("ElementType", "MET_USHORT"), ("ElementDataFile", "in.raw")])
        + b"a prefix"
        + pack(">H", [v + 1024 for v in VALUES]),
    )
    save(
        d,
        "mha-4d-double",
        0,
        mhd([("NDims", "4"), ("DimSize", "4 3 2 2"), ("ElementSpacing", "1 1 1 1"), ("ElementType", "MET_DOUBLE"), ("ElementDataFile", "LOCAL")])
        + pack("<d", VALUES) * 2,
    )


# ---------------------------------------------------------------------------
# DICOM (flags bit 0: load IM0 instead of the folder; files joined by SEPARATOR)

SEPARATOR = b"--brickcast-slice--"
EXPLICIT_LE, IMPLICIT_LE, EXPLICIT_BE = "1.2.840.10008.1.2.1", "1.2.840.10008.1.2", "1.2.840.10008.1.2.2"
DEFLATED, RLE = "1.2.840.10008.1.2.1.99", "1.2.840.10008.1.2.5"
CT_IMAGE, MR_IMAGE, ENHANCED_CT, RT_DOSE = (
    "1.2.840.10008.5.1.4.1.1.2",
    "1.2.840.10008.5.1.4.1.1.4",
    "1.2.840.10008.5.1.4.1.1.2.1",
    "1.2.840.10008.5.1.4.1.1.481.2",
)
LONG_VRS = {b"OB", b"OD", b"OF", b"OL", b"OV", b"OW", b"SQ", b"UC", b"UN", b"UR", b"UT", b"SV", b"UV"}
BINARY = {"US": "H", "SS": "h", "UL": "I", "SL": "i", "FL": "f", "FD": "d", "OW": "H", "OL": "I"}
UNDEFINED = 0xFFFFFFFF


def value_bytes(vr, v, e):
    if vr == "SQ":
        return v  # already encoded items
    if isinstance(v, (bytes, bytearray)):
        b = bytes(v)
    elif vr in BINARY:
        b = pack(e + BINARY[vr], v if isinstance(v, list) else [v])
    else:
        b = str(v).encode("ascii")
    if len(b) % 2:
        b += b"\0" if vr in ("UI", "OB") else b" "
    return b


def element(tag, vr, v, ts, length=None):
    """One data element in transfer syntax `ts` ('ile', 'ele' or 'ebe')."""
    e = ">" if ts == "ebe" else "<"
    b = value_bytes(vr, v, e)
    n = len(b) if length is None else length
    g, el = tag
    if ts == "ile":
        return struct.pack(e + "HHI", g, el, n) + b
    if vr.encode() in LONG_VRS:
        return struct.pack(e + "HH2sHI", g, el, vr.encode(), 0, n) + b
    return struct.pack(e + "HH2sH", g, el, vr.encode(), n) + b


def dataset(elements, ts):
    return b"".join(element(t, vr, v, ts, *rest) for t, vr, v, *rest in sorted(elements, key=lambda x: x[0]))


def sequence(tag, items, ts, undefined=False):
    """A sequence element of items (each a list of elements)."""
    e = ">" if ts == "ebe" else "<"
    body = b""
    for item in items:
        ib = dataset(item, ts)
        if undefined:
            body += struct.pack(e + "HHI", 0xFFFE, 0xE000, UNDEFINED) + ib + struct.pack(e + "HHI", 0xFFFE, 0xE00D, 0)
        else:
            body += struct.pack(e + "HHI", 0xFFFE, 0xE000, len(ib)) + ib
    if undefined:
        body += struct.pack(e + "HHI", 0xFFFE, 0xE0DD, 0)
        return (tag, "SQ", body, UNDEFINED)
    return (tag, "SQ", body)


def dicom_file(elements, ts_uid, sop_class, sop_uid, deflate=False):
    ts = {IMPLICIT_LE: "ile", EXPLICIT_BE: "ebe"}.get(ts_uid, "ele")
    meta = dataset(
        [
            ((2, 1), "OB", b"\0\1"),
            ((2, 2), "UI", sop_class),
            ((2, 3), "UI", sop_uid),
            ((2, 0x10), "UI", ts_uid),
            ((2, 0x12), "UI", "1.2.826.0.1.3680043.10.1083.1"),
        ],
        "ele",
    )
    meta = element((2, 0), "UL", len(meta), "ele") + meta
    body = dataset(elements + [((8, 0x16), "UI", sop_class), ((8, 0x18), "UI", sop_uid)], ts)
    if deflate:
        c = zlib.compressobj(9, zlib.DEFLATED, -15)
        body = c.compress(body) + c.flush()
    return b"\0" * 128 + b"DICM" + meta + body


def image_elements(series, z, rows=3, cols=4, bits=16, stored=12, signed=True, mono="MONOCHROME2", modality="CT", spacing="0.7\\0.7"):
    return [
        ((8, 0x60), "CS", modality),
        ((0x8, 0x103E), "LO", "fuzz seed"),
        ((0x20, 0xD), "UI", "1.2.826.0.1.3680043.10.1083.2"),
        ((0x20, 0xE), "UI", series),
        ((0x20, 0x11), "IS", "7"),
        ((0x20, 0x13), "IS", str(int(z))),
        ((0x20, 0x32), "DS", f"-120.5\\-80\\{z}"),
        ((0x20, 0x37), "DS", "1\\0\\0\\0\\1\\0"),
        ((0x28, 0x2), "US", 1),
        ((0x28, 0x4), "CS", mono),
        ((0x28, 0x10), "US", rows),
        ((0x28, 0x11), "US", cols),
        ((0x28, 0x30), "DS", spacing),
        ((0x28, 0x100), "US", bits),
        ((0x28, 0x101), "US", stored),
        ((0x28, 0x102), "US", stored - 1),
        ((0x28, 0x103), "US", 1 if signed else 0),
    ]


def ct_series(ts_uid, n=3, series="1.2.826.0.1.3680043.10.1083.3", deflate=False, **kw):
    files = []
    for k in range(n):
        els = image_elements(series, 2.5 * k, **kw)
        bits = kw.get("bits", 16)
        px = [(v + 37 * k) % (1 << (kw.get("stored", 12) - 1)) for v in range(12)]
        if bits == 8:
            pixels = ((0x7FE0, 0x10), "OB", bytes(px))
        else:
            pixels = ((0x7FE0, 0x10), "OW", px)
        els += [((0x28, 0x1052), "DS", "-1024"), ((0x28, 0x1053), "DS", "1"), pixels]
        files.append(dicom_file(els, ts_uid, CT_IMAGE, f"{series}.{k + 1}", deflate=deflate))
    return files


def rle_segment(data):
    """PackBits literal runs (at most 128 bytes each)."""
    out = b""
    for i in range(0, len(data), 128):
        chunk = data[i : i + 128]
        out += bytes([len(chunk) - 1]) + chunk
    return out + (b"\0" if len(out) % 2 else b"")


def rle_frame(samples):
    hi = rle_segment(bytes((s >> 8) & 0xFF for s in samples))
    lo = rle_segment(bytes(s & 0xFF for s in samples))
    header = struct.pack("<16I", 2, 64, 64 + len(hi), *([0] * 13))
    return header + hi + lo


def encapsulated(fragments):
    """PixelData as an encapsulated fragment sequence (empty offset table)."""
    body = struct.pack("<HHI", 0xFFFE, 0xE000, 0)
    for f in fragments:
        f = f + (b"\0" if len(f) % 2 else b"")
        body += struct.pack("<HHI", 0xFFFE, 0xE000, len(f)) + f
    body += struct.pack("<HHI", 0xFFFE, 0xE0DD, 0)
    return ((0x7FE0, 0x10), "OB", body, UNDEFINED)


def make_dicom():
    d = seeds("dicom_series")
    join = SEPARATOR.join
    save(d, "ct-explicit-le-3-slices", 0, join(ct_series(EXPLICIT_LE)))
    save(d, "ct-implicit-le-2-slices", 0, join(ct_series(IMPLICIT_LE, n=2)))
    save(d, "explicit-be-unsigned-monochrome1", 0, join(ct_series(EXPLICIT_BE, n=2, signed=False, mono="MONOCHROME1")))
    save(d, "deflated-8bit-load-one-file", 1, join(ct_series(DEFLATED, n=2, deflate=True, bits=8, stored=8, signed=False)))

    # RLE lossless: two slices, one fragment each.
    series = "1.2.826.0.1.3680043.10.1083.4"
    rle = []
    for k in range(2):
        els = image_elements(series, 3.0 * k, stored=16, signed=False, modality="MR")
        els.append(encapsulated([rle_frame([(v * 1000 + k) & 0xFFFF for v in range(12)])]))
        rle.append(dicom_file(els, RLE, MR_IMAGE, f"{series}.{k + 1}"))
    save(d, "rle-2-slices", 0, join(rle))

    # Enhanced multi-frame CT: per-frame positions and rescales (undefined-length sequences).
    series = "1.2.826.0.1.3680043.10.1083.5"
    ts = "ele"
    els = [e for e in image_elements(series, 0) if e[0] not in ((0x20, 0x32), (0x20, 0x37), (0x28, 0x30))]
    shared = [
        sequence((0x28, 0x9110), [[((0x18, 0x50), "DS", "2"), ((0x28, 0x30), "DS", "0.5\\0.5")]], ts),
        sequence((0x20, 0x9116), [[((0x20, 0x37), "DS", "1\\0\\0\\0\\0\\-1")]], ts),
    ]
    per_frame = [
        [
            sequence((0x20, 0x9113), [[((0x20, 0x32), "DS", f"0\\{2 * f}\\0")]], ts, undefined=True),
            sequence((0x28, 0x9145), [[((0x28, 0x1052), "DS", "-1024"), ((0x28, 0x1053), "DS", "1")]], ts, undefined=True),
            sequence((0x20, 0x9111), [[((0x20, 0x9128), "UL", 1)]], ts, undefined=True),
        ]
        for f in (2, 0, 1)
    ]
    els += [
        ((0x28, 0x8), "IS", "3"),
        sequence((0x5200, 0x9229), [shared], ts, undefined=True),
        sequence((0x5200, 0x9230), per_frame, ts, undefined=True),
        ((0x7FE0, 0x10), "OW", [(v * 31) % 2048 for v in range(36)]),
    ]
    save(d, "enhanced-ct-3-frames", 1, dicom_file(els, EXPLICIT_LE, ENHANCED_CT, f"{series}.1"))

    # RT dose: 32-bit, frames along GridFrameOffsetVector, DoseGridScaling.
    series = "1.2.826.0.1.3680043.10.1083.6"
    els = image_elements(series, 0, bits=32, stored=32, signed=False, modality="RTDOSE")
    els += [
        ((0x28, 0x8), "IS", "2"),
        ((0x28, 0x9), "AT", struct.pack("<HH", 0x3004, 0x000C)),
        ((0x3004, 0x2), "CS", "GY"),
        ((0x3004, 0xC), "DS", "0\\3"),
        ((0x3004, 0xE), "DS", "1e-5"),
        ((0x7FE0, 0x10), "OW", pack("<I", [v * 100003 for v in range(24)])),
    ]
    save(d, "rtdose-32bit-grid-offsets", 1, dicom_file(els, EXPLICIT_LE, RT_DOSE, f"{series}.1"))

    # Two series in one folder: the larger (2 slices) is picked, with a note.
    mixed = ct_series(EXPLICIT_LE, n=2) + ct_series(EXPLICIT_LE, n=1, series="1.2.826.0.1.3680043.10.1083.7")
    save(d, "two-series", 0, join(mixed))

    # A DICOMDIR next to two slices: loading it loads its folder.
    dicomdir = dicom_file(
        [((4, 0x1130), "CS", "FUZZ"), sequence((4, 0x1220), [[((4, 0x1430), "CS", "IMAGE")]], "ele")],
        EXPLICIT_LE,
        "1.2.840.10008.1.3.10",
        "1.2.826.0.1.3680043.10.1083.8",
    )
    save(d, "dicomdir-and-slices", 1, join([dicomdir] + ct_series(EXPLICIT_LE, n=2)))

    # A JPEG baseline file whose fragment is not a JPEG: reaches the codec's error path.
    series = "1.2.826.0.1.3680043.10.1083.9"
    jpg = []
    for k in range(2):
        els = image_elements(series, 1.0 * k, bits=8, stored=8, signed=False)
        els.append(encapsulated([b"\xff\xd8\xff\xdb\x00\x43\x00" + bytes(64) + b"\xff\xd9"]))
        jpg.append(dicom_file(els, "1.2.840.10008.1.2.4.50", CT_IMAGE, f"{series}.{k + 1}"))
    save(d, "jpeg-baseline-bad-fragment", 0, join(jpg))


# ---------------------------------------------------------------------------
# raw (16 option bytes: dims u16×3, dtype, endian, header offset u16, spacing exponents ×3, spare ×3)


def make_raw():
    d = seeds("raw")

    def opts(dims, dtype, big=0, offset=0, exps=(0, 0, 1)):
        return struct.pack("<3HBBH3b3x", *dims, dtype, big, offset, *exps)

    # save() prepends a mode byte; raw has none, so write these directly.
    (d / "seed-int16-le").write_bytes(opts(DIMS, 3) + pack("<h", VALUES))
    (d / "seed-float32-be-offset").write_bytes(opts(DIMS, 6, big=1, offset=6) + b"header" + pack(">f", VALUES))
    (d / "seed-uint8").write_bytes(opts(DIMS, 0, exps=(-1, -1, 2)) + bytes(range(24)))


# ---------------------------------------------------------------------------
# VTK XML ImageData (no mode byte: the input is the file)


def make_vti():
    import base64

    d = seeds("vti")
    le16 = pack("<h", VALUES)

    def vti(fmt, text, extra="", appended=b"", attrs=' header_type="UInt64"'):
        head = (
            f'<?xml version="1.0"?>\n<VTKFile type="ImageData" version="1.0" byte_order="LittleEndian"{attrs}>\n'
            '<ImageData WholeExtent="1 4 0 2 -1 0" Origin="-120.5 -80 33" Spacing="0.7 0.7 2.5" '
            'Direction="0 1 0 -1 0 0 0 0 1">\n<Piece Extent="1 4 0 2 -1 0">\n<PointData Scalars="hu">\n'
            f'<DataArray type="Int16" Name="hu" format="{fmt}"{extra}>\n{text}\n</DataArray>\n'
            "</PointData>\n<CellData>\n</CellData>\n</Piece>\n</ImageData>\n"
        ).encode()
        tail = b'<AppendedData encoding="raw">\n _' + appended + b"\n</AppendedData>\n" if appended else b""
        return head + tail + b"</VTKFile>\n"

    def blocks(data, size):
        parts = [zlib.compress(data[i : i + size]) for i in range(0, len(data), size)]
        words = [len(parts), size, len(data) % size] + [len(p) for p in parts]
        return pack("<Q", words), b"".join(parts)

    (d / "seed-ascii").write_bytes(vti("ascii", " ".join(map(str, VALUES))))
    (d / "seed-binary").write_bytes(vti("binary", base64.b64encode(pack("<Q", [len(le16)]) + le16).decode()))
    h, z = blocks(le16, 16)
    comp = ' header_type="UInt64" compressor="vtkZLibDataCompressor"'
    (d / "seed-binary-zlib").write_bytes(vti("binary", (base64.b64encode(h) + base64.b64encode(z)).decode(), attrs=comp))
    (d / "seed-appended-zlib").write_bytes(vti("appended", "", ' offset="0"', h + z, attrs=comp))
    h32 = pack("<I", [len(le16)])
    (d / "seed-appended-raw-u32").write_bytes(vti("appended", "", ' offset="0"', h32 + le16, attrs=' header_type="UInt32"'))


def make_zarr():
    """OME-Zarr stores: group metadata, array 0's metadata and its one chunk,
    joined by the separator (see fuzz/fuzz_targets/zarr.rs)."""
    import json

    d = seeds("zarr")
    sep = b"--brickcast-file--"
    shape = [DIMS[2], DIMS[1], DIMS[0]]  # z, y, x: C order is i fastest
    le16 = pack("<h", VALUES)
    axes = [{"name": n, "type": "space", "unit": "millimeter"} for n in "zyx"]
    transforms = [{"type": "scale", "scale": [2.0, 1.0, 0.5]}, {"type": "translation", "translation": [-3.0, 4.5, 10.0]}]
    multiscale = {"axes": axes, "datasets": [{"path": "0", "coordinateTransformations": transforms}]}
    two_levels = dict(multiscale, datasets=multiscale["datasets"] + [{"path": "1", "coordinateTransformations": transforms}])
    orient = {"origin": [1.0, 2.0, 3.0], "direction": [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]}

    def v3_group(ms, extra=None):
        attrs = {"ome": {"version": "0.5", "multiscales": [ms]}}
        if extra:
            attrs["brickcast"] = extra
        return json.dumps({"zarr_format": 3, "node_type": "group", "attributes": attrs}).encode()

    def v3_array(codecs):
        return json.dumps({
            "zarr_format": 3, "node_type": "array", "shape": shape, "data_type": "int16",
            "chunk_grid": {"name": "regular", "configuration": {"chunk_shape": shape}},
            "chunk_key_encoding": {"name": "default", "configuration": {"separator": "/"}},
            "fill_value": 0, "codecs": codecs,
        }).encode()

    raw = [{"name": "bytes", "configuration": {"endian": "little"}}]
    gz = raw + [{"name": "gzip", "configuration": {"level": 1}}]
    save(d, "v3-raw", 0, sep.join([v3_group(multiscale), v3_array(raw), le16]))
    save(d, "v3-gzip-oriented", 0, sep.join([v3_group(multiscale, orient), v3_array(gz), gzip.compress(le16, mtime=0)]))
    save(d, "v3-two-levels-level1", 2, sep.join([v3_group(two_levels), v3_array(raw), le16]))
    save(d, "v3-budget-1k", 4, sep.join([v3_group(two_levels), v3_array(raw), le16]))
    v2_attrs = json.dumps({"multiscales": [dict(multiscale, version="0.4")]}).encode()
    v2_array = json.dumps({
        "zarr_format": 2, "shape": shape, "chunks": shape, "dtype": "<i2",
        "compressor": None, "fill_value": 0, "order": "C", "filters": None,
    }).encode()
    save(d, "v2-raw", 1, sep.join([v2_attrs, v2_array, le16]))
    save(d, "v2-budget-1g", 7, sep.join([v2_attrs, v2_array, le16]))


if __name__ == "__main__":
    make_nrrd()
    make_nifti()
    make_metaimage()
    make_dicom()
    make_raw()
    make_vti()
    make_zarr()
    for t in sorted(OUT.iterdir()):
        files = sorted(t.iterdir())
        print(f"{t.name}: {len(files)} files, {sum(f.stat().st_size for f in files)} bytes")
