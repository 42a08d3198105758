// A tiny CT series for the e2e test: explicit-VR little-endian DICOM files
// written byte by byte (no DICOM library in web/), one 16-bit slice each, a
// bright ball in the middle. `corrupt` appends junk after a file's data set,
// which brickcast-io reads as malformed: the file is skipped with a warning.

import { appendFileSync, mkdirSync, writeFileSync } from "node:fs";
import { join } from "node:path";

const LONG_VRS = new Set(["OB", "OW", "OF", "SQ", "UT", "UN"]);

/** One element: tag, VR, value (a string, padded to even length, or bytes). */
function element(group, elem, vr, value) {
  let bytes = typeof value === "string" ? Buffer.from(value, "latin1") : Buffer.from(value);
  if (bytes.length % 2) bytes = Buffer.concat([bytes, Buffer.from([vr === "UI" ? 0 : 0x20])]);
  const long = LONG_VRS.has(vr);
  const head = Buffer.alloc(long ? 12 : 8);
  head.writeUInt16LE(group, 0);
  head.writeUInt16LE(elem, 2);
  head.write(vr, 4, "latin1");
  if (long) head.writeUInt32LE(bytes.length, 8);
  else head.writeUInt16LE(bytes.length, 6);
  return Buffer.concat([head, bytes]);
}

const us = (v) => {
  const b = Buffer.alloc(2);
  b.writeUInt16LE(v);
  return b;
};

/** One slice file: `size`² pixels of 1 mm at z = 2·k mm, of a series of `n` slices. */
function slice(k, n, size) {
  const series = "1.2.826.0.1.3680043.10.1401.1";
  const sop = `${series}.${k + 1}`;
  const ct = "1.2.840.10008.5.1.4.1.1.2";
  const pixels = Buffer.alloc(2 * size * size);
  const c = (size - 1) / 2;
  for (let y = 0; y < size; y++) {
    for (let x = 0; x < size; x++) {
      const r = Math.hypot(x - c, y - c, ((k - (n - 1) / 2) * size) / n);
      // 1424 stored = 400 HU (bone) inside the ball, air outside.
      pixels.writeUInt16LE(r < size * 0.35 ? 1424 : 24, 2 * (y * size + x));
    }
  }
  const body = [
    element(0x0008, 0x0016, "UI", ct),
    element(0x0008, 0x0018, "UI", sop),
    element(0x0008, 0x0060, "CS", "CT"),
    element(0x0008, 0x103e, "LO", "brickcast e2e ball"),
    element(0x0020, 0x000e, "UI", series),
    element(0x0020, 0x0013, "IS", String(k + 1)),
    element(0x0020, 0x0032, "DS", `0\\0\\${2 * k}`),
    element(0x0020, 0x0037, "DS", "1\\0\\0\\0\\1\\0"),
    element(0x0028, 0x0002, "US", us(1)),
    element(0x0028, 0x0004, "CS", "MONOCHROME2"),
    element(0x0028, 0x0010, "US", us(size)),
    element(0x0028, 0x0011, "US", us(size)),
    element(0x0028, 0x0030, "DS", "1\\1"),
    element(0x0028, 0x0100, "US", us(16)),
    element(0x0028, 0x0101, "US", us(16)),
    element(0x0028, 0x0102, "US", us(15)),
    element(0x0028, 0x0103, "US", us(0)),
    element(0x0028, 0x1052, "DS", "-1024"),
    element(0x0028, 0x1053, "DS", "1"),
    element(0x7fe0, 0x0010, "OW", pixels),
  ];
  const meta = Buffer.concat([
    element(0x0002, 0x0001, "OB", [0, 1]),
    element(0x0002, 0x0002, "UI", ct),
    element(0x0002, 0x0003, "UI", sop),
    element(0x0002, 0x0010, "UI", "1.2.840.10008.1.2.1"),
    element(0x0002, 0x0012, "UI", "1.2.826.0.1.3680043.10.1401"),
  ]);
  const length = Buffer.alloc(4);
  length.writeUInt32LE(meta.length);
  return Buffer.concat([Buffer.alloc(128), Buffer.from("DICM"), element(0x0002, 0x0000, "UL", length), meta, ...body]);
}

/** Writes `n` slices of `size`² into `dir` (IM000.dcm …); returns the file paths. */
export function writeSeries(dir, n = 32, size = 64) {
  mkdirSync(dir, { recursive: true });
  const files = [];
  for (let k = 0; k < n; k++) {
    const p = join(dir, `IM${String(k).padStart(3, "0")}.dcm`);
    writeFileSync(p, slice(k, n, size));
    files.push(p);
  }
  return files;
}

/** Junk after the data set: the file no longer parses (as in crates/io's tests). */
export function corrupt(file) {
  appendFileSync(file, Buffer.alloc(1001, 0x5a));
}
