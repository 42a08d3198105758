//! brickcast-io integration tests: raw, NRRD and PNG on files made here,
//! bad input of every kind (each must be an `Err` naming the file and the
//! problem, never a panic), and the fetched sample data when present.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use brickcast_core::math::{Mat3, Vec3};
use brickcast_core::{Geometry, ValueMapping, Volume};
use brickcast_io::{nrrd, png_out, raw, DType, Endian, Error, ErrorKind, LoadOptions, RawOptions};

// ---------------------------------------------------------------------------
// Helpers

/// A fresh directory for one test.
fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir()
        .join(format!("brickcast-io-tests-{}", std::process::id()))
        .join(test);
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

fn write_file(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    fs::write(&p, bytes).unwrap();
    p
}

/// An attached NRRD: `header` lines (without the magic), a blank line, `data`.
fn nrrd_bytes(header: &str, data: &[u8]) -> Vec<u8> {
    let mut b = format!("NRRD0004\n{header}\n").into_bytes();
    b.push(b'\n');
    b.extend_from_slice(data);
    b
}

fn gzip(data: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(data).unwrap();
    e.finish().unwrap()
}

fn i16_le(v: &[i16]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// `n` HU-like samples: a ramp from -1000.
fn ramp(n: usize) -> Vec<i16> {
    (0..n).map(|i| (i as i32 * 37 % 3000 - 1000) as i16).collect()
}

/// Asserts an error whose Display names the file and contains every needle.
#[track_caller]
fn assert_err<T: std::fmt::Debug>(r: Result<T, Error>, file: &Path, needles: &[&str]) -> Error {
    let e = r.expect_err("expected an error");
    let msg = e.to_string();
    let name = file.file_name().unwrap().to_string_lossy();
    assert!(msg.contains(&*name), "error does not name {name}: {msg}");
    for n in needles {
        assert!(msg.contains(n), "error lacks '{n}': {msg}");
    }
    e
}

const HDR_I16: &str = "type: short\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: raw";

// ---------------------------------------------------------------------------
// Raw

#[test]
fn raw_loads_every_dtype_and_byte_order() {
    let dir = scratch("raw_dtypes");
    let vals: Vec<f64> = (0..24).map(|i| (i * 5) as f64).collect();
    for d in DType::ALL {
        for endian in [Endian::Little, Endian::Big] {
            let mut bytes = vec![0xAB; 10]; // a 10-byte header to skip
            for &v in &vals {
                let mut le = match d {
                    DType::U8 => vec![v as u8],
                    DType::I8 => vec![(v - 60.0) as i8 as u8],
                    DType::U16 => (v as u16).to_le_bytes().to_vec(),
                    DType::I16 => ((v - 60.0) as i16).to_le_bytes().to_vec(),
                    DType::U32 => (v as u32).to_le_bytes().to_vec(),
                    DType::I32 => ((v - 60.0) as i32).to_le_bytes().to_vec(),
                    DType::F32 => (v as f32).to_le_bytes().to_vec(),
                    DType::F64 => v.to_le_bytes().to_vec(),
                };
                if endian == Endian::Big {
                    le.reverse();
                }
                bytes.extend(le);
            }
            let p = write_file(&dir, &format!("{d}-{endian}.raw"), &bytes);
            let opts = RawOptions {
                dims: [4, 3, 2],
                dtype: d,
                endian,
                spacing: [0.5, 0.75, 2.0],
                header_offset: 10,
            };
            let l = brickcast_io::load(
                &p,
                &LoadOptions {
                    raw: Some(opts.clone()),
                    ..Default::default()
                },
            )
            .unwrap();
            let signed = matches!(d, DType::I8 | DType::I16 | DType::I32);
            for (n, &v) in vals.iter().enumerate() {
                let want = if signed { v - 60.0 } else { v };
                assert_eq!(l.volume.value(n % 4, (n / 4) % 3, n / 12), want, "{d} {endian} voxel {n}");
            }
            assert_eq!(l.volume.geometry().spacing, [0.5, 0.75, 2.0]);
            assert_eq!(l.info.format, "raw");
            assert_eq!(l.info.dtype, d.name());
            if d == DType::I16 {
                assert_eq!(l.volume.mapping(), ValueMapping::SIGNED16);
            }
        }
    }
}

#[test]
fn raw_offset_past_end() {
    let dir = scratch("raw_offset");
    let p = write_file(&dir, "small.raw", &[0; 100]);
    let mut o = RawOptions::new([2, 2, 2], DType::U8);
    o.header_offset = 500;
    let e = assert_err(raw::load(&p, &o), &p, &["500", "past the end", "100 bytes"]);
    assert!(matches!(e.kind, ErrorKind::Truncated(_)));
}

#[test]
fn raw_shorter_than_dims_states_both_sizes() {
    let dir = scratch("raw_short");
    let p = write_file(&dir, "short.raw", &[0; 100]);
    let mut o = RawOptions::new([4, 4, 4], DType::I16);
    o.header_offset = 4;
    let e = assert_err(raw::load(&p, &o), &p, &["128 bytes", "96 bytes", "int16"]);
    assert!(matches!(e.kind, ErrorKind::Truncated(_)));
}

#[test]
fn raw_huge_dims_fail_fast() {
    let dir = scratch("raw_huge");
    let p = write_file(&dir, "tiny.raw", &[0; 8]);
    let t = Instant::now();
    let e = assert_err(raw::load(&p, &RawOptions::new([1_000_000; 3], DType::F64)), &p, &["too large"]);
    assert!(matches!(e.kind, ErrorKind::Volume(_)));
    assert!(t.elapsed() < Duration::from_secs(1));
}

#[test]
fn raw_bad_spacing() {
    let dir = scratch("raw_spacing");
    let p = write_file(&dir, "v.raw", &[0; 8]);
    for s in [f64::NAN, 0.0, -1.0, f64::INFINITY] {
        let mut o = RawOptions::new([2, 2, 2], DType::U8);
        o.spacing = [1.0, s, 1.0];
        assert_err(raw::load(&p, &o), &p, &["spacing"]);
    }
}

#[test]
fn raw_trailing_bytes_are_noted() {
    let dir = scratch("raw_trailing");
    let p = write_file(&dir, "v.raw", &[7; 12]);
    let l = raw::load(&p, &RawOptions::new([2, 2, 2], DType::U8)).unwrap();
    assert!(
        l.info.notes.iter().any(|n| n.contains("4 bytes after the data")),
        "{:?}",
        l.info.notes
    );
}

#[test]
fn dispatch_by_extension() {
    let dir = scratch("dispatch");
    let p = write_file(&dir, "v.raw", &[0; 8]);
    let e = assert_err(brickcast_io::load(&p, &LoadOptions::default()), &p, &["--raw-dims"]);
    assert!(matches!(e.kind, ErrorKind::NeedsRawOptions), "{e:?}");
    let p = write_file(&dir, "v.xyz", &[0; 8]);
    let e = assert_err(brickcast_io::load(&p, &LoadOptions::default()), &p, &["unknown file type"]);
    assert!(matches!(&e.kind, ErrorKind::UnknownFormat { name } if name == "v.xyz"), "{e:?}");
    let p = dir.join("missing.nrrd");
    assert_err(brickcast_io::load(&p, &LoadOptions::default()), &p, &[]);
    let data = i16_le(&ramp(24));
    let format = |p: &Path| brickcast_io::load(p, &LoadOptions::default()).map(|l| l.info.format);
    let p = write_file(&dir, "V.NRRD", &nrrd_bytes(HDR_I16, &data));
    assert_eq!(format(&p).unwrap(), "nrrd");
    // No extension: recognized by its magic.
    let p = write_file(&dir, "volume", &nrrd_bytes(HDR_I16, &data));
    assert!(nrrd::has_magic(&p));
    assert_eq!(format(&p).unwrap(), "nrrd");
}

// ---------------------------------------------------------------------------
// NRRD: reading

#[test]
fn nrrd_attached_raw_lps() {
    let dir = scratch("nrrd_lps");
    let hu = ramp(24);
    let hdr = "# a comment\ntype: signed short\ndimension: 3\nspace: left-posterior-superior\nsizes: 4 3 2\n\
               space directions: (0.5,0,0) (0,-0.75,0) (0,0,2)\nkinds: domain domain domain\n\
               endian: little\nencoding: raw\nspace origin: (10,-20,30.5)\ncontent: test volume\nmy key:=my value";
    let p = write_file(&dir, "v.nrrd", &nrrd_bytes(hdr, &i16_le(&hu)));
    let l = nrrd::load(&p).unwrap();
    let v = &l.volume;
    assert_eq!(v.dims(), [4, 3, 2]);
    assert_eq!(v.mapping(), ValueMapping::SIGNED16);
    for (n, &h) in hu.iter().enumerate() {
        assert_eq!(v.value(n % 4, (n / 4) % 3, n / 12), h as f64);
    }
    let g = v.geometry();
    assert_eq!(g.spacing, [0.5, 0.75, 2.0]);
    assert_eq!(g.origin, [10.0, -20.0, 30.5]);
    assert_eq!(g.direction, Mat3::diag([1.0, -1.0, 1.0]));
    assert_eq!(l.info.format, "nrrd");
    assert_eq!(l.info.dtype, "int16");
    assert_eq!(l.info.description.as_deref(), Some("test volume"));
    assert!(l.info.has_patient_orientation);
}

#[test]
fn nrrd_ras_is_converted_to_lps() {
    let dir = scratch("nrrd_ras");
    let hdr = "type: uchar\ndimension: 3\nspace: RAS\nsizes: 2 2 2\n\
               space directions: (1,0,0) (0,2,0) (0,0,3)\nencoding: raw\nspace origin: (5,6,7)";
    let p = write_file(&dir, "ras.nrrd", &nrrd_bytes(hdr, &[1, 2, 3, 4, 5, 6, 7, 8]));
    let l = nrrd::load(&p).unwrap();
    let g = l.volume.geometry();
    assert_eq!(g.spacing, [1.0, 2.0, 3.0]);
    assert_eq!(g.origin, [-5.0, -6.0, 7.0]);
    assert_eq!(g.direction, Mat3::diag([-1.0, -1.0, 1.0]));
    // The same world point either way: voxel (1,1,1) is RAS (6,8,10) = LPS (-6,-8,10).
    assert_eq!(l.volume.world_from_index([1.0, 1.0, 1.0]).to_array(), [-6.0, -8.0, 10.0]);
    assert_eq!(l.volume.mapping(), ValueMapping::IDENTITY);
    assert_eq!(l.volume.get(1, 1, 1), 8);
    assert!(l.info.notes.iter().any(|n| n.contains("LPS")), "{:?}", l.info.notes);
}

#[test]
fn nrrd_oblique_directions_are_normalized() {
    let dir = scratch("nrrd_oblique");
    let (c, s) = (0.6, 0.8);
    let hdr = format!(
        "type: uchar\ndimension: 3\nspace: LPS\nsizes: 2 2 2\nspace directions: ({},{},0) ({},{},0) (0,0,1.5)\nencoding: raw",
        2.0 * c,
        2.0 * s,
        -s,
        c
    );
    let p = write_file(&dir, "obl.nrrd", &nrrd_bytes(&hdr, &[0; 8]));
    let g = *nrrd::load(&p).unwrap().volume.geometry();
    assert!((g.spacing[0] - 2.0).abs() < 1e-12 && (g.spacing[1] - 1.0).abs() < 1e-12);
    assert!((g.direction.col(0) - Vec3::new(c, s, 0.0)).length() < 1e-12);
    assert!((g.direction.col(1) - Vec3::new(-s, c, 0.0)).length() < 1e-12);
}

#[test]
fn nrrd_spacings_without_directions() {
    let dir = scratch("nrrd_spacings");
    let hdr = "type: float\ndimension: 3\nsizes: 2 2 2\nspacings: 0.5 0.5 1.25\nendian: big\nencoding: raw";
    let data: Vec<u8> = (0..8).flat_map(|i| (i as f32 * 0.25).to_be_bytes()).collect();
    let p = write_file(&dir, "sp.nrrd", &nrrd_bytes(hdr, &data));
    let l = nrrd::load(&p).unwrap();
    assert_eq!(l.volume.geometry().spacing, [0.5, 0.5, 1.25]);
    assert_eq!(l.volume.geometry().direction, Mat3::IDENTITY);
    assert!((l.volume.value(1, 1, 1) - 1.75).abs() < 1e-4);
    assert!(!l.info.has_patient_orientation);
    assert_eq!(l.info.dtype, "float32");
}

#[test]
fn nrrd_bad_spacing_nan_zero_negative() {
    let dir = scratch("nrrd_bad_spacing");
    for (i, sp) in ["nan 1 1", "1 0 1", "1 1 -2"].into_iter().enumerate() {
        let hdr = format!("type: uchar\ndimension: 3\nsizes: 2 2 2\nspacings: {sp}\nencoding: raw");
        let p = write_file(&dir, &format!("sp{i}.nrrd"), &nrrd_bytes(&hdr, &[0; 8]));
        assert_err(nrrd::load(&p), &p, &["spacing"]);
    }
    let hdr = "type: uchar\ndimension: 3\nspace: LPS\nsizes: 2 2 2\nspace directions: (1,0,0) (0,0,0) (0,0,1)\nencoding: raw";
    let p = write_file(&dir, "zero-dir.nrrd", &nrrd_bytes(hdr, &[0; 8]));
    assert_err(nrrd::load(&p), &p, &["axis 1", "length"]);
    let hdr = "type: uchar\ndimension: 3\nspace: LPS\nsizes: 2 2 2\nspace directions: (1,0,0) (2,0,0) (0,0,1)\nencoding: raw";
    let p = write_file(&dir, "collinear.nrrd", &nrrd_bytes(hdr, &[0; 8]));
    assert_err(nrrd::load(&p), &p, &["direction"]);
    let hdr = "type: uchar\ndimension: 3\nspace: LPS\nsizes: 2 2 2\nspace directions: (1,0,0) (0,nan,0) (0,0,1)\nencoding: raw";
    let p = write_file(&dir, "nan-dir.nrrd", &nrrd_bytes(hdr, &[0; 8]));
    assert_err(nrrd::load(&p), &p, &["space directions", "finite"]);
}

#[test]
fn nrrd_gzip_and_zlib() {
    let dir = scratch("nrrd_gzip");
    let hu = ramp(24);
    let hdr = HDR_I16.replace("encoding: raw", "encoding: gzip");
    let p = write_file(&dir, "gz.nrrd", &nrrd_bytes(&hdr, &gzip(&i16_le(&hu))));
    let v = nrrd::load(&p).unwrap().volume;
    assert_eq!(v.value(3, 2, 1), hu[23] as f64);

    // A trailing newline after the gzip member is ignored (as zlib's gzread does).
    let mut trailing = gzip(&i16_le(&hu));
    trailing.push(b'\n');
    let p = write_file(&dir, "gz-newline.nrrd", &nrrd_bytes(&hdr, &trailing));
    let l = nrrd::load(&p).unwrap();
    assert_eq!(l.volume.value(3, 2, 1), hu[23] as f64);
    assert!(
        l.info.notes.iter().any(|n| n.contains("after the last gzip member")),
        "{:?}",
        l.info.notes
    );
    // Two concatenated members are one stream.
    let bytes = i16_le(&hu);
    let mut two = gzip(&bytes[..20]);
    two.extend(gzip(&bytes[20..]));
    let p = write_file(&dir, "gz-two.nrrd", &nrrd_bytes(&hdr, &two));
    assert_eq!(nrrd::load(&p).unwrap().volume.value(3, 2, 1), hu[23] as f64);

    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    z.write_all(&i16_le(&hu)).unwrap();
    let hdr = HDR_I16.replace("encoding: raw", "encoding: gz");
    let p = write_file(&dir, "zlib.nrrd", &nrrd_bytes(&hdr, &z.finish().unwrap()));
    assert_eq!(nrrd::load(&p).unwrap().volume.value(3, 2, 1), hu[23] as f64);
}

#[test]
fn nrrd_ascii_and_hex() {
    let dir = scratch("nrrd_text");
    let hdr = "type: int\ndimension: 3\nsizes: 2 2 2\nencoding: ascii";
    let p = write_file(&dir, "a.nrrd", &nrrd_bytes(hdr, b"-5 4 3\n2, 1 0\n60000 7\n"));
    let v = nrrd::load(&p).unwrap().volume;
    assert_eq!(v.value(0, 0, 0), -5.0);
    assert_eq!(v.value(0, 0, 1), 1.0);
    assert_eq!(v.value(0, 1, 1), 60000.0);
    let p = write_file(&dir, "short.nrrd", &nrrd_bytes(hdr, b"1 2 3 4 5 6 7"));
    assert_err(nrrd::load(&p), &p, &["13 bytes", "8 values"]);
    let p = write_file(&dir, "fewer.nrrd", &nrrd_bytes(hdr, b"1 2 3 4 5 6 77777"));
    assert_err(nrrd::load(&p), &p, &["only 7 values", "8"]);
    let p = write_file(&dir, "more.nrrd", &nrrd_bytes(hdr, b"1 2 3 4 5 6 7 8 9"));
    assert_err(nrrd::load(&p), &p, &["more than the 8 values"]);
    let p = write_file(&dir, "junk.nrrd", &nrrd_bytes(hdr, b"1 2 3 4 five 6 7 8"));
    assert_err(nrrd::load(&p), &p, &["five"]);
    let hdr8 = "type: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: text";
    let p = write_file(&dir, "range.nrrd", &nrrd_bytes(hdr8, b"1 2 3 4 5 6 7 256"));
    assert_err(nrrd::load(&p), &p, &["256", "uint8"]);

    let hdr = "type: ushort\ndimension: 3\nsizes: 2 2 2\nendian: big\nencoding: hex";
    let p = write_file(&dir, "h.nrrd", &nrrd_bytes(hdr, b"0001 0002 0003 0004\n0005 0006 0007 ff08\n"));
    let v = nrrd::load(&p).unwrap().volume;
    assert_eq!(v.get(1, 0, 0), 2);
    assert_eq!(v.get(1, 1, 1), 0xff08);
    let p = write_file(&dir, "hbad.nrrd", &nrrd_bytes(hdr, b"0001 0002 0003 0004\n0005 0006 0007 zz08\n"));
    assert_err(nrrd::load(&p), &p, &["hex digit"]);
}

#[test]
fn nrrd_detached_with_line_and_byte_skip() {
    let dir = scratch("nrrd_detached");
    let hu = ramp(24);
    let mut data = b"first line\nsecond line\nXYZ".to_vec();
    data.extend(i16_le(&hu));
    fs::create_dir_all(dir.join("sub")).unwrap();
    write_file(&dir, "sub/v.raw", &data);
    let hdr = "NRRD0004\ntype: short\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: raw\n\
               data file: sub/v.raw\nline skip: 2\nbyte skip: 3\n";
    let p = write_file(&dir, "v.nhdr", hdr.as_bytes());
    let v = nrrd::load(&p).unwrap().volume;
    assert_eq!(v.value(0, 0, 0), hu[0] as f64);
    assert_eq!(v.value(3, 2, 1), hu[23] as f64);

    // byte skip -1: the data are the last bytes of the file.
    let hdr = "NRRD0004\ntype: short\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: raw\ndatafile: sub/v.raw\nbyte skip: -1\n";
    let p = write_file(&dir, "tail.nhdr", hdr.as_bytes());
    assert_eq!(nrrd::load(&p).unwrap().volume.value(3, 2, 1), hu[23] as f64);

    // Gzip detached data.
    write_file(&dir, "v.raw.gz", &gzip(&i16_le(&hu)));
    let hdr = "NRRD0004\ntype: short\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: gzip\ndata file: v.raw.gz\n\n";
    let p = write_file(&dir, "gz.nhdr", hdr.as_bytes());
    assert_eq!(nrrd::load(&p).unwrap().volume.value(3, 2, 1), hu[23] as f64);

    // Detached data too short: the error names the data file and the header.
    write_file(&dir, "cut.raw", &i16_le(&hu)[..40]);
    let hdr = "NRRD0004\ntype: short\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: raw\ndata file: cut.raw\n";
    let p = write_file(&dir, "cut.nhdr", hdr.as_bytes());
    let e = assert_err(nrrd::load(&p), &p, &["cut.raw", "48 bytes", "40 bytes"]);
    assert!(matches!(e.kind, ErrorKind::Truncated(_)));

    let hdr = "NRRD0004\ntype: short\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: raw\ndata file: nope.raw\n";
    let p = write_file(&dir, "missing.nhdr", hdr.as_bytes());
    assert_err(nrrd::load(&p), &p, &["nope.raw", "does not exist"]);

    let hdr = "NRRD0004\ntype: short\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: raw\ndata file: LIST\nv.raw\n";
    let p = write_file(&dir, "list.nhdr", hdr.as_bytes());
    let e = assert_err(nrrd::load(&p), &p, &["LIST"]);
    assert!(matches!(e.kind, ErrorKind::Unsupported(_)));

    let hdr = "NRRD0004\ntype: short\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: raw\ndata file: v%03d.raw 1 2 1\n";
    let p = write_file(&dir, "pattern.nhdr", hdr.as_bytes());
    assert!(matches!(nrrd::load(&p).unwrap_err().kind, ErrorKind::Unsupported(_)));

    let p = write_file(
        &dir,
        "nodata.nhdr",
        b"NRRD0004\ntype: short\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: raw\n",
    );
    assert_err(nrrd::load(&p), &p, &["data file"]);
}

#[test]
fn nrrd_4d_singleton_and_not() {
    let dir = scratch("nrrd_4d");
    let hdr = "type: uchar\ndimension: 4\nspace: LPS\nsizes: 1 2 2 2\n\
               space directions: none (1,0,0) (0,1,0) (0,0,1)\nkinds: list domain domain domain\nencoding: raw";
    let p = write_file(&dir, "lead.nrrd", &nrrd_bytes(hdr, &[1, 2, 3, 4, 5, 6, 7, 8]));
    let v = nrrd::load(&p).unwrap().volume;
    assert_eq!(v.dims(), [2, 2, 2]);
    assert_eq!(v.get(1, 1, 1), 8);

    let hdr = "type: uchar\ndimension: 4\nsizes: 2 2 2 1\nencoding: raw";
    let p = write_file(&dir, "trail.nrrd", &nrrd_bytes(hdr, &[1, 2, 3, 4, 5, 6, 7, 8]));
    assert_eq!(nrrd::load(&p).unwrap().volume.dims(), [2, 2, 2]);

    let hdr = "type: uchar\ndimension: 4\nsizes: 2 2 2 3\nkinds: domain domain domain time\nencoding: raw";
    let p = write_file(&dir, "time.nrrd", &nrrd_bytes(hdr, &[0; 24]));
    let e = assert_err(nrrd::load(&p), &p, &["axis 3", "time", "3 samples", "--frame"]);
    assert!(matches!(e.kind, ErrorKind::Unsupported(_)));
    // One frame of it: stacked volumes (axis 3) and interleaved samples (axis 0).
    let stacked: Vec<u8> = (0..24).collect();
    let p = write_file(&dir, "time2.nrrd", &nrrd_bytes(hdr, &stacked));
    let v = nrrd::load_frame(&p, Some(1)).unwrap().volume;
    assert_eq!((v.dims(), v.get(0, 0, 0), v.get(1, 1, 1)), ([2, 2, 2], 8, 15));
    assert_err(nrrd::load_frame(&p, Some(3)), &p, &["frame 3 requested", "frames 0..2"]);
    let hdr = "type: uchar\ndimension: 4\nsizes: 3 2 2 2\nkinds: list domain domain domain\nencoding: raw";
    let p = write_file(&dir, "list.nrrd", &nrrd_bytes(hdr, &stacked));
    let v = nrrd::load_frame(&p, Some(2)).unwrap().volume;
    assert_eq!((v.get(0, 0, 0), v.get(1, 0, 0), v.get(1, 1, 1)), (2, 5, 23));

    let hdr = "type: uchar\ndimension: 3\nsizes: 3 4 4\nkinds: RGB-color domain domain\nencoding: raw";
    let p = write_file(&dir, "rgb.nrrd", &nrrd_bytes(hdr, &[0; 48]));
    assert!(matches!(nrrd::load(&p).unwrap_err().kind, ErrorKind::Unsupported(_)));

    let hdr = "type: uchar\ndimension: 2\nsizes: 4 4\nencoding: raw";
    let p = write_file(&dir, "2d.nrrd", &nrrd_bytes(hdr, &[0; 16]));
    let e = assert_err(nrrd::load(&p), &p, &["dimension 2"]);
    assert!(matches!(e.kind, ErrorKind::Unsupported(_)));
}

#[test]
fn nrrd_measurement_frame_and_unknown_fields_are_noted() {
    let dir = scratch("nrrd_notes");
    let hdr = "type: uchar\ndimension: 3\nspace: RAS\nsizes: 2 2 2\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n\
               measurement frame: (1,0,0) (0,1,0) (0,0,1)\nfrobnicate: yes\nencoding: raw";
    let p = write_file(&dir, "mf.nrrd", &nrrd_bytes(hdr, &[0; 8]));
    let notes = nrrd::load(&p).unwrap().info.notes;
    assert!(notes.iter().any(|n| n.contains("measurement frame")), "{notes:?}");
    assert!(notes.iter().any(|n| n.contains("frobnicate")), "{notes:?}");
}

#[test]
fn nrrd_crlf_header() {
    let dir = scratch("nrrd_crlf");
    let mut b = b"NRRD0005\r\ntype: uchar\r\ndimension: 3\r\nsizes: 2 2 2\r\nencoding: raw\r\n\r\n".to_vec();
    b.extend([9u8; 8]);
    let p = write_file(&dir, "crlf.nrrd", &b);
    assert_eq!(nrrd::load(&p).unwrap().volume.get(1, 1, 1), 9);
}

// ---------------------------------------------------------------------------
// NRRD: bad input. Each is an Err naming the file and the problem.

#[test]
fn nrrd_truncated_attached_raw() {
    let dir = scratch("bad_trunc_raw");
    let data = i16_le(&ramp(24));
    let p = write_file(&dir, "trunc.nrrd", &nrrd_bytes(HDR_I16, &data[..30]));
    let e = assert_err(nrrd::load(&p), &p, &["48 bytes", "30 bytes"]);
    assert!(matches!(e.kind, ErrorKind::Truncated(_)));
}

#[test]
fn nrrd_truncated_gzip() {
    let dir = scratch("bad_trunc_gz");
    let hdr = HDR_I16.replace("raw", "gzip");
    let gz = gzip(&i16_le(&ramp(24)));
    for cut in [gz.len() - 1, gz.len() - 9, gz.len() / 2, 12, 1, 0] {
        let p = write_file(&dir, &format!("cut{cut}.nrrd"), &nrrd_bytes(&hdr, &gz[..cut]));
        let e = assert_err(nrrd::load(&p), &p, &[]);
        assert!(matches!(e.kind, ErrorKind::Truncated(_) | ErrorKind::Invalid(_)), "{e}");
    }
    // All data present but the trailer's CRC is wrong.
    let mut bad_crc = gz.clone();
    let at = gz.len() - 8;
    bad_crc[at] ^= 0xff;
    let p = write_file(&dir, "crc.nrrd", &nrrd_bytes(&hdr, &bad_crc));
    let e = assert_err(nrrd::load(&p), &p, &["corrupt"]);
    assert!(matches!(e.kind, ErrorKind::Invalid(_)), "{e}");
}

#[test]
fn nrrd_gzip_byte_skip_applies_to_decompressed_data() {
    let dir = scratch("gz_skip");
    let hu = ramp(24);
    let mut raw = b"0123456789".to_vec();
    raw.extend(i16_le(&hu));
    let hdr = format!("{}\nbyte skip: 10", HDR_I16.replace("raw", "gzip"));
    let p = write_file(&dir, "skip.nrrd", &nrrd_bytes(&hdr, &gzip(&raw)));
    assert_eq!(nrrd::load(&p).unwrap().volume.value(3, 2, 1), hu[23] as f64);
    let hdr = format!("{}\nbyte skip: 100", HDR_I16.replace("raw", "gzip"));
    let p = write_file(&dir, "skip-past.nrrd", &nrrd_bytes(&hdr, &gzip(&raw)));
    assert_err(nrrd::load(&p), &p, &["byte skip: 100"]);
}

#[test]
fn nrrd_header_lies_about_size() {
    let dir = scratch("bad_lying");
    let data = i16_le(&ramp(24));
    let big = HDR_I16.replace("sizes: 4 3 2", "sizes: 40 30 20");
    let p = write_file(&dir, "lie-raw.nrrd", &nrrd_bytes(&big, &data));
    let e = assert_err(nrrd::load(&p), &p, &["48000 bytes", "48 bytes"]);
    assert!(matches!(e.kind, ErrorKind::Truncated(_)));

    let big_gz = big.replace("raw", "gzip");
    let p = write_file(&dir, "lie-gz.nrrd", &nrrd_bytes(&big_gz, &gzip(&data)));
    let e = assert_err(nrrd::load(&p), &p, &["48 bytes", "48000"]);
    assert!(matches!(e.kind, ErrorKind::Truncated(_)));
}

#[test]
fn nrrd_gzip_bomb_cannot_allocate_past_the_header() {
    let dir = scratch("bad_bomb");
    // 64 MiB of zeros compress to ~64 KiB; the header promises 64 bytes.
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    let zeros = vec![0u8; 1 << 20];
    for _ in 0..64 {
        e.write_all(&zeros).unwrap();
    }
    let hdr = "type: uchar\ndimension: 3\nsizes: 4 4 4\nencoding: gzip";
    let p = write_file(&dir, "bomb.nrrd", &nrrd_bytes(hdr, &e.finish().unwrap()));
    let t = Instant::now();
    let e = assert_err(nrrd::load(&p), &p, &["more than", "64 bytes"]);
    assert!(matches!(e.kind, ErrorKind::Invalid(_)));
    assert!(t.elapsed() < Duration::from_secs(1), "{:?}", t.elapsed());
}

#[test]
fn nrrd_huge_sizes_fail_fast() {
    let dir = scratch("bad_huge");
    for enc in ["raw", "gzip", "ascii"] {
        let hdr = format!("type: short\ndimension: 3\nsizes: 1000000 1000000 1000000\nendian: little\nencoding: {enc}");
        let p = write_file(&dir, &format!("huge-{enc}.nrrd"), &nrrd_bytes(&hdr, &[0; 16]));
        let t = Instant::now();
        let e = assert_err(nrrd::load(&p), &p, &["too large"]);
        assert!(matches!(e.kind, ErrorKind::Volume(_)));
        assert!(t.elapsed() < Duration::from_secs(1));
    }
    // Overflowing usize is a parse error, not a wrap-around.
    let hdr = "type: short\ndimension: 3\nsizes: 99999999999999999999999 2 2\nendian: little\nencoding: raw";
    let p = write_file(&dir, "overflow.nrrd", &nrrd_bytes(hdr, &[0; 16]));
    assert_err(nrrd::load(&p), &p, &["sizes", "99999999999999999999999"]);
    // Within limits but bigger than the file: refused before allocating.
    let hdr = "type: double\ndimension: 3\nsizes: 2048 2048 2048\nendian: little\nencoding: raw";
    let p = write_file(&dir, "big.nrrd", &nrrd_bytes(hdr, &[0; 16]));
    let t = Instant::now();
    assert_err(nrrd::load(&p), &p, &["68719476736 bytes"]);
    assert!(t.elapsed() < Duration::from_secs(1));
}

#[test]
fn nrrd_bad_header_fields() {
    let dir = scratch("bad_fields");
    let data = i16_le(&ramp(24));
    let cases: &[(&str, String, &[&str], bool)] = &[
        (
            "unknown-type",
            HDR_I16.replace("short", "quaternion"),
            &["unknown type", "quaternion"],
            false,
        ),
        ("int64", HDR_I16.replace("short", "long long"), &["64-bit"], true),
        (
            "unknown-enc",
            HDR_I16.replace("encoding: raw", "encoding: lzma9"),
            &["unknown encoding", "lzma9"],
            false,
        ),
        ("bzip2", HDR_I16.replace("encoding: raw", "encoding: bzip2"), &["bzip2"], true),
        ("no-sizes", HDR_I16.replace("sizes: 4 3 2\n", ""), &["'sizes' is missing"], false),
        ("no-type", HDR_I16.replace("type: short\n", ""), &["'type' is missing"], false),
        (
            "no-dimension",
            HDR_I16.replace("dimension: 3\n", ""),
            &["'dimension' is missing"],
            false,
        ),
        (
            "no-encoding",
            HDR_I16.replace("\nencoding: raw", ""),
            &["'encoding' is missing"],
            false,
        ),
        (
            "no-endian",
            HDR_I16.replace("endian: little\n", ""),
            &["'endian' is missing"],
            false,
        ),
        ("bad-endian", HDR_I16.replace("little", "middle"), &["middle"], false),
        ("sizes-junk", HDR_I16.replace("4 3 2", "4 x 2"), &["sizes", "'x'"], false),
        ("sizes-zero", HDR_I16.replace("4 3 2", "4 0 2"), &["sizes", "'0'"], false),
        ("sizes-count", HDR_I16.replace("4 3 2", "4 3"), &["2 sizes", "dimension 3"], false),
        ("sizes-one", HDR_I16.replace("4 3 2", "4 3 1"), &["at least 2"], false),
        (
            "dimension-junk",
            HDR_I16.replace("dimension: 3", "dimension: three"),
            &["three"],
            false,
        ),
        ("duplicate", format!("{HDR_I16}\ntype: short"), &["appears twice"], false),
        (
            "garbage-line",
            format!("{HDR_I16}\nthis is not a field"),
            &["line 7", "not a field"],
            false,
        ),
        (
            "unknown-space",
            format!("{HDR_I16}\nspace: up-down-charm"),
            &["unknown space"],
            false,
        ),
        (
            "time-space",
            format!("{HDR_I16}\nspace: right-anterior-superior-time"),
            &["time"],
            true,
        ),
        (
            "dirs-no-space",
            format!("{HDR_I16}\nspace directions: (1,0,0) (0,1,0) (0,0,1)"),
            &["without 'space'"],
            false,
        ),
        (
            "dirs-count",
            format!("{HDR_I16}\nspace: LPS\nspace directions: (1,0,0) (0,1,0)"),
            &["2 entries"],
            false,
        ),
        (
            "origin-bad",
            format!("{HDR_I16}\nspace: LPS\nspace origin: (1,2)"),
            &["space origin"],
            false,
        ),
        ("byte-skip", format!("{HDR_I16}\nbyte skip: -7"), &["byte skip", "-7"], false),
        ("line-skip-past", format!("{HDR_I16}\nline skip: 1000"), &["line skip"], false),
        ("version", HDR_I16.to_string(), &["NRRD version"], true),
    ];
    for (name, hdr, needles, unsupported) in cases {
        let mut bytes = nrrd_bytes(hdr, &data);
        if *name == "version" {
            bytes[7] = b'9';
        }
        let p = write_file(&dir, &format!("{name}.nrrd"), &bytes);
        let e = assert_err(nrrd::load(&p), &p, needles);
        assert_eq!(matches!(e.kind, ErrorKind::Unsupported(_)), *unsupported, "{name}: {e}");
    }
}

#[test]
fn not_nrrd_at_all() {
    let dir = scratch("bad_magic");
    let p = write_file(&dir, "empty.nrrd", b"");
    assert_err(nrrd::load(&p), &p, &["empty"]);
    let p = write_file(&dir, "png.nrrd", b"\x89PNG\r\n\x1a\n rest");
    assert_err(nrrd::load(&p), &p, &["not a NRRD file"]);
    let p = write_file(&dir, "binary.nrrd", &vec![0xffu8; 3 << 20]);
    assert_err(nrrd::load(&p), &p, &["not a NRRD file"]);
    let mut long = b"NRRD0004\n".to_vec();
    long.extend(std::iter::repeat_n(b"# comment\n".as_slice(), 120_000).flatten());
    let p = write_file(&dir, "endless.nrrd", &long);
    assert_err(nrrd::load(&p), &p, &["no blank line"]);
}

/// Every prefix of a valid file, and many one-byte corruptions, give a
/// result (Ok or Err) and never a panic.
#[test]
fn nrrd_prefixes_and_corruptions_never_panic() {
    let dir = scratch("fuzz");
    let hdr = "type: short\ndimension: 3\nspace: RAS\nsizes: 4 3 2\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n\
               endian: little\nencoding: gzip\nspace origin: (1,2,3)";
    let good = nrrd_bytes(hdr, &gzip(&i16_le(&ramp(24))));
    let p = dir.join("f.nrrd");
    for cut in 0..good.len() {
        fs::write(&p, &good[..cut]).unwrap();
        assert!(nrrd::load(&p).is_err(), "prefix {cut} loaded");
    }
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    for _ in 0..1000 {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        let mut b = good.clone();
        let at = (seed % b.len() as u64) as usize;
        b[at] = (seed >> 32) as u8;
        fs::write(&p, &b).unwrap();
        let _ = nrrd::load(&p);
    }
}

// ---------------------------------------------------------------------------
// NRRD: writing

fn roundtrip(dir: &Path, name: &str, v: &Volume) -> Volume {
    let p = dir.join(name);
    nrrd::write(&p, v).unwrap();
    let l = nrrd::load(&p).unwrap();
    assert!(l.info.has_patient_orientation);
    assert_eq!(l.volume.dims(), v.dims());
    l.volume
}

fn geometry_lps() -> Geometry {
    Geometry {
        spacing: [0.7421875, 0.7421875, 2.5],
        origin: [-190.12, -180.5, 1021.75],
        direction: Mat3::diag([1.0, -1.0, -1.0]),
    }
}

#[test]
fn nrrd_write_roundtrip_exact() {
    let dir = scratch("write_rt");
    let dims = [9, 7, 5];
    let n: i32 = 9 * 7 * 5;
    let g = geometry_lps();

    // HU: short, identical stored values, mapping and geometry.
    let hu: Vec<i16> = (0..n).map(|i| (i * 911 % 65536 - 32768) as i16).collect();
    let v = Volume::from_i16(dims, &hu, g).unwrap();
    let r = roundtrip(&dir, "hu.nrrd", &v);
    assert_eq!(r.data(), v.data());
    assert_eq!(r.mapping(), ValueMapping::SIGNED16);
    assert_eq!(r.geometry(), v.geometry());
    let header = fs::read(dir.join("hu.nrrd")).unwrap();
    assert!(header.starts_with(b"NRRD0004\n"));
    assert!(String::from_utf8_lossy(&header[..400]).contains("type: short"));

    // u8: ushort, identity.
    let u8s: Vec<u8> = (0..n).map(|i| (i * 7 % 256) as u8).collect();
    let v = Volume::from_u8(dims, &u8s, g).unwrap();
    let r = roundtrip(&dir, "u8.nrrd", &v);
    assert_eq!(r.data(), v.data());
    assert_eq!(r.mapping(), ValueMapping::IDENTITY);

    // Quantized floats: ushort with the mapping recorded and restored.
    let f: Vec<f32> = (0..n).map(|i| (i as f32 * 0.013).sin() * 3.5).collect();
    let v = Volume::from_f32(dims, &f, g).unwrap();
    let r = roundtrip(&dir, "f.nrrd", &v);
    assert_eq!(r.data(), v.data());
    assert_eq!(r.mapping(), v.mapping());
    assert_eq!(r.geometry(), v.geometry());

    // Integral with a non-HU offset: short data values; values identical.
    let ints: Vec<f64> = (0..n).map(|i| (i % 500) as f64 - 1024.0).collect();
    let v = Volume::from_f64_values(dims, &ints, g).unwrap();
    let r = roundtrip(&dir, "int.nrrd", &v);
    for k in 0..5 {
        for j in 0..7 {
            for i in 0..9 {
                assert_eq!(r.value(i, j, k), v.value(i, j, k));
            }
        }
    }
}

#[test]
fn nrrd_write_roundtrip_oblique_geometry() {
    let dir = scratch("write_oblique");
    let rot = Mat3::rotation(Vec3::new(1.0, 2.0, 3.0).normalized(), 27.0);
    let g = Geometry {
        direction: rot,
        ..geometry_lps()
    };
    let v = Volume::from_i16([3, 3, 3], &ramp(27), g).unwrap();
    let r = roundtrip(&dir, "obl.nrrd", &v);
    assert_eq!(r.data(), v.data());
    let (a, b) = (r.geometry(), v.geometry());
    assert_eq!(a.origin, b.origin);
    for c in 0..3 {
        assert!((a.spacing[c] - b.spacing[c]).abs() < 1e-12);
        assert!((a.direction.col(c) - b.direction.col(c)).length() < 1e-12);
    }
}

#[test]
fn nrrd_write_failure_leaves_no_file() {
    let dir = scratch("write_fail");
    let v = Volume::from_i16([2, 2, 2], &ramp(8), Geometry::default()).unwrap();
    let p = dir.join("no-such-dir").join("out.nrrd");
    assert_err(nrrd::write(&p, &v), &p, &[]);
    assert!(fs::read_dir(&dir).unwrap().next().is_none());
}

// ---------------------------------------------------------------------------
// PNG

#[test]
fn png_rgba_and_rgb_roundtrip() {
    let dir = scratch("png");
    let (w, h) = (5u32, 3u32);
    let rgba: Vec<u8> = (0..w * h * 4).map(|i| (i * 13 % 256) as u8).collect();
    let p = dir.join("a.png");
    png_out::write_png_rgba8(&p, w, h, &rgba).unwrap();
    let (info, pixels) = decode_png(&p);
    assert_eq!((info.width, info.height, info.color_type), (w, h, png::ColorType::Rgba));
    assert_eq!(pixels, rgba);

    let rgb: Vec<u8> = (0..w * h * 3).map(|i| (i * 7 % 256) as u8).collect();
    let p = dir.join("b.png");
    png_out::write_png_rgb8(&p, w, h, &rgb).unwrap();
    let (info, pixels) = decode_png(&p);
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(pixels, rgb);

    let p = dir.join("bad.png");
    assert_err(png_out::write_png_rgba8(&p, w, h, &rgb), &p, &["45 bytes", "needs 60"]);
    assert!(!p.exists());
}

fn decode_png(p: &Path) -> (png::OutputInfo, Vec<u8>) {
    let dec = png::Decoder::new(std::io::BufReader::new(fs::File::open(p).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (info, buf)
}

// ---------------------------------------------------------------------------
// Sample data (scripts/fetch-sample-data.sh)

pub fn sample(name: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data").join(name);
    if p.exists() {
        Some(p)
    } else {
        println!("note: {} absent; run scripts/fetch-sample-data.sh to test it", p.display());
        None
    }
}

/// CTChest4.nrrd (slicerio 1.4.0): int32, gzip, LPS with negative x and y
/// directions. Header: sizes 128 128 34; space directions
/// (-3.04687595367432,0,0) (0,-3.04687595367432,0) (0,0,9.9999999999999964);
/// space origin (193.09599304199222,216.39599609374994,-340.24999999999994).
#[test]
// The literals are the header's text, digit for digit.
#[allow(clippy::excessive_precision)]
fn sample_ct_chest() {
    let Some(p) = sample("CTChest4.nrrd") else {
        return;
    };
    let l = nrrd::load(&p).unwrap();
    let v = &l.volume;
    assert_eq!(v.dims(), [128, 128, 34]);
    let g = v.geometry();
    assert_eq!(g.spacing, [3.04687595367432, 3.04687595367432, 9.9999999999999964]);
    assert_eq!(g.direction, Mat3::diag([-1.0, -1.0, 1.0]));
    assert_eq!(g.origin, [193.09599304199222, 216.39599609374994, -340.24999999999994]);
    assert!(l.info.has_patient_orientation);
    assert_eq!((l.info.format.as_str(), l.info.dtype.as_str()), ("nrrd", "int32"));

    // Integral int32 HU are stored exactly (scale 1). -3024 pads outside
    // the scanner's field of view.
    assert_eq!(v.mapping().scale, 1.0);
    assert_eq!(v.value_range(), (-3024.0, 3070.0));
    let hu = |s: u16| v.mapping().to_value(s as f64);
    // Air outside the body is about -1000 HU, and there is a lot of it.
    let air_hu = v.value(0, 64, 17);
    assert!((-1100.0..=-900.0).contains(&air_hu), "air {air_hu}");
    let air = v.data().iter().filter(|&&s| (-1100.0..=-900.0).contains(&hu(s))).count();
    assert!(air > 100_000, "{air} air voxels");
    // Bone is above 300 HU; soft tissue at the centre of the middle slice.
    let bone = v.data().iter().filter(|&&s| hu(s) > 300.0).count();
    assert!(bone > 1000, "{bone} bone voxels");
    assert_eq!(v.value(64, 64, 17), 1.0);
    // LPS: voxel (127, 127, 33) lies at origin - 127·sx in x and y, + 33·sz in z.
    let far = v.world_from_index([127.0, 127.0, 33.0]).to_array();
    assert!((far[0] - (193.09599304199222 - 127.0 * 3.04687595367432)).abs() < 1e-9);
    assert!((far[2] - (-340.24999999999994 + 33.0 * 9.9999999999999964)).abs() < 1e-9);

    // Writing it back and reading again keeps the values and the geometry.
    let dir = scratch("sample_ct_chest");
    let out = dir.join("CTChest4-brickcast.nrrd");
    nrrd::write(&out, v).unwrap();
    let r = nrrd::load(&out).unwrap().volume;
    assert_eq!(r.geometry(), v.geometry());
    assert_eq!(r.value_range(), v.value_range());
    assert_eq!(r.value(64, 64, 17), v.value(64, 64, 17));
}

// ---------------------------------------------------------------------------
// Regressions found by fuzzing (fuzz/run.sh; the inputs are in fuzz/corpus/)

/// fuzz/corpus/nrrd/crash-empty-last-line-overflow: a header whose last
/// fragment is a lone "\r" without "\n" reached `text.len() - 1` on an empty
/// line (an overflow panic).
#[test]
fn nrrd_header_ending_in_a_lone_cr_is_not_a_panic() {
    let dir = scratch("nrrd_lone_cr");
    write_file(&dir, "v.raw", &[7; 8]);
    let p = write_file(
        &dir,
        "v.nhdr",
        b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: v.raw\n\r",
    );
    let v = nrrd::load(&p).unwrap().volume;
    assert_eq!((v.dims(), v.value(1, 1, 1)), ([2, 2, 2], 7.0));
    // The same on an attached file: not a panic, an error naming the file.
    let p = write_file(&dir, "cr.nrrd", b"NRRD0004\ntype: uchar\n\r");
    assert_err(nrrd::load(&p), &p, &[]);
}

/// fuzz/corpus/raw/crash-tiny-spacing-not-invertible: spacings that are
/// finite and > 0 but whose product is below what `Mat3::inverse` inverts
/// passed validation, and `Geometry::voxel_from_world` (the renderer's ray
/// setup) then panicked.
#[test]
fn spacing_too_small_to_invert_is_an_error() {
    let dir = scratch("tiny_spacing");
    let p = write_file(&dir, "v.raw", &[0; 8]);
    for spacing in [[1e-5; 3], [0.5, 6.938893903907228e-18, 0.5], [1e200, 1e200, 1.0]] {
        let o = RawOptions {
            spacing,
            ..RawOptions::new([2, 2, 2], DType::U8)
        };
        assert_err(raw::load(&p, &o), &p, &["spacing", "inverted"]);
    }
    let p = write_file(
        &dir,
        "v.nrrd",
        &nrrd_bytes(
            "type: uchar\ndimension: 3\nsizes: 2 2 2\nspacings: 1e-5 1e-5 1e-5\nencoding: raw",
            &[0; 8],
        ),
    );
    assert_err(nrrd::load(&p), &p, &["spacing", "inverted"]);
    // Small but real spacings (micro-CT, 1 µm) still load.
    let p = write_file(
        &dir,
        "micro.nrrd",
        &nrrd_bytes(
            "type: uchar\ndimension: 3\nsizes: 2 2 2\nspacings: 1e-3 1e-3 1e-3\nencoding: raw",
            &[0; 8],
        ),
    );
    nrrd::load(&p).unwrap().volume.geometry().voxel_from_world();
}

/// fuzz/corpus/raw/crash-f64-extremes-infinite-range: float64 samples from
/// -f64::MAX to ~0 gave a quantization scale whose product with 65535
/// overflowed, so the volume's value range ended at +inf.
#[test]
fn float64_extremes_are_an_error_not_an_infinite_value_range() {
    let dir = scratch("f64_extremes");
    let values = [
        -f64::MAX,
        2.33419537006e-313,
        2.08e-322,
        8.854e-321,
        1.39064994160909e-309,
        f64::NAN,
        f64::NAN,
        0.0,
    ];
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_be_bytes()).collect();
    let p = write_file(&dir, "v.raw", &bytes);
    let o = RawOptions {
        endian: Endian::Big,
        ..RawOptions::new([2, 2, 2], DType::F64)
    };
    assert_err(raw::load(&p, &o), &p, &["value mapping"]);
    // A wide but representable range still loads, quantized.
    let bytes: Vec<u8> = [-1e300, 1e300, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
        .iter()
        .flat_map(|v: &f64| v.to_be_bytes())
        .collect();
    let p = write_file(&dir, "w.raw", &bytes);
    let (lo, hi) = raw::load(&p, &o).unwrap().volume.value_range();
    assert!(lo.is_finite() && hi.is_finite() && lo < hi, "{lo}..{hi}");
}
