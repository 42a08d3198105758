//! Every streaming loader, with chunk boundaries anywhere (also inside
//! samples), gives the volume the decoders before streaming gave
//! ([`crate::oracle`]), with the same notes.

use std::io::Write;
use std::path::{Path, PathBuf};

use brickcast_core::Volume;

use crate::error::Error;
use crate::oracle::{self as before, assert_same, values};
use crate::sample::{DType, Endian};
use crate::stream::with_chunk_bytes;
use crate::{metaimage, nifti, nrrd, raw, LoadOptions, RawOptions};

fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir()
        .join(format!("brickcast-io-stream-{}", std::process::id()))
        .join(test);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn gzip(data: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(data).unwrap();
    e.finish().unwrap()
}

fn zlib(data: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(data).unwrap();
    e.finish().unwrap()
}

/// A NIfTI-1 `.nii` header (352 bytes with the extension flag) for `dims`
/// of datatype `code`, little-endian, pixdim spacing, no sform/qform.
fn nii_header(dims: [usize; 3], code: i16, bits: i16, slope: f32, inter: f32) -> Vec<u8> {
    let mut h = vec![0u8; 352];
    h[0..4].copy_from_slice(&348i32.to_le_bytes());
    for (i, d) in [3, dims[0], dims[1], dims[2], 1, 1, 1, 1].iter().enumerate() {
        h[40 + 2 * i..42 + 2 * i].copy_from_slice(&(*d as i16).to_le_bytes());
    }
    h[70..72].copy_from_slice(&code.to_le_bytes());
    h[72..74].copy_from_slice(&bits.to_le_bytes());
    for (i, p) in [1.0f32, 0.5, 0.75, 1.25, 1.0, 1.0, 1.0, 1.0].iter().enumerate() {
        h[76 + 4 * i..80 + 4 * i].copy_from_slice(&p.to_le_bytes());
    }
    h[108..112].copy_from_slice(&352f32.to_le_bytes());
    h[112..116].copy_from_slice(&slope.to_le_bytes());
    h[116..120].copy_from_slice(&inter.to_le_bytes());
    h[344..348].copy_from_slice(b"n+1\0");
    h
}

/// Loads `path` with chunks of many sizes, also 1 byte and sizes that
/// split samples, and checks every load gives `want` (and the same notes).
#[track_caller]
fn check_chunked(what: &str, load: &dyn Fn() -> Result<crate::Loaded, Error>, want: &Volume) {
    let reference = load().unwrap_or_else(|e| panic!("{what}: {e}"));
    assert_same(&reference.volume, want, what);
    for chunk in [1, 2, 3, 5, 7, 13, 4093] {
        let l = with_chunk_bytes(chunk, load).unwrap_or_else(|e| panic!("{what} chunk {chunk}: {e}"));
        assert_same(&l.volume, want, &format!("{what} chunk {chunk}"));
        assert_eq!(l.info.notes, reference.info.notes, "{what} chunk {chunk}");
    }
}

/// Odd dims: rows, slices and the volume end mid-chunk.
const DIMS: [usize; 3] = [7, 5, 3];
const VOXELS: usize = 105;

/// One element type as every format names it.
struct Case {
    dtype: DType,
    endian: Endian,
    nrrd_type: &'static str,
    nii_code: i16,
    met: &'static str,
    tag: String,
    data: Vec<u8>,
}

#[test]
fn every_loader_streams_to_the_volumes_before_streaming() {
    let dir = scratch("loaders");
    for (dtype, nrrd_type, nii_code, met) in [
        (DType::I16, "short", 4i16, "MET_SHORT"),
        (DType::U8, "uchar", 2, "MET_UCHAR"),
        (DType::U16, "ushort", 512, "MET_USHORT"),
        (DType::F32, "float", 16, "MET_FLOAT"),
        (DType::F64, "double", 64, "MET_DOUBLE"),
        (DType::I32, "int", 8, "MET_INT"),
    ] {
        for endian in [Endian::Little, Endian::Big] {
            let c = Case {
                dtype,
                endian,
                nrrd_type,
                nii_code,
                met,
                tag: format!("{dtype}-{endian}"),
                data: values(dtype, endian, VOXELS, dtype != DType::F32),
            };
            raw_streams(&dir, &c);
            nrrd_streams(&dir, &c);
            // Little-endian NIfTI headers only.
            if endian == Endian::Little {
                nifti_streams(&dir, &c);
            }
            metaimage_streams(&dir, &c);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Raw, with a header offset that misaligns the samples.
fn raw_streams(dir: &Path, c: &Case) {
    let p = dir.join(format!("{}.raw", c.tag));
    std::fs::write(&p, [&b"abc"[..], &c.data, b"xy"].concat()).unwrap();
    let opts = RawOptions {
        endian: c.endian,
        header_offset: 3,
        spacing: [0.5, 0.75, 1.25],
        ..RawOptions::new(DIMS, c.dtype)
    };
    let g = raw::load(&p, &opts).unwrap().volume.geometry().to_owned();
    let want = before::decode_samples(&c.data, c.dtype, c.endian, DIMS, g).unwrap();
    check_chunked(&format!("raw {}", c.tag), &|| raw::load(&p, &opts), &want);
}

/// NRRD: raw, gzip with a byte skip, zlib, in two gzip members.
fn nrrd_streams(dir: &Path, c: &Case) {
    let (nrrd_type, endian, data) = (c.nrrd_type, c.endian, &c.data);
    let hdr = format!("NRRD0004\ntype: {nrrd_type}\ndimension: 3\nsizes: 7 5 3\nendian: {endian}\nspacings: 0.5 0.75 1.25\n");
    let variants: [(&str, String, Vec<u8>); 4] = [
        ("raw", "encoding: raw\n".into(), data.clone()),
        (
            "gzip",
            "encoding: gzip\nbyte skip: 5\n".into(),
            gzip(&[&b"12345"[..], data].concat()),
        ),
        ("zlib", "encoding: gzip\n".into(), zlib(data)),
        ("members", "encoding: gz\n".into(), [gzip(&data[..33]), gzip(&data[33..])].concat()),
    ];
    for (name, fields, body) in variants {
        let p = dir.join(format!("{}-{name}.nrrd", c.tag));
        std::fs::write(&p, [format!("{hdr}{fields}\n").into_bytes(), body].concat()).unwrap();
        let g = nrrd::load(&p).unwrap().volume.geometry().to_owned();
        let want = before::decode_samples(data, c.dtype, endian, DIMS, g).unwrap();
        check_chunked(&format!("nrrd {name} {}", c.tag), &|| nrrd::load(&p), &want);
    }
}

/// NIfTI-1 `.nii` and `.nii.gz`, unscaled and scaled.
fn nifti_streams(dir: &Path, c: &Case) {
    for (slope, inter) in [(0.0f32, 0.0f32), (1.0, -1024.0), (0.5, 3.0)] {
        let bits = c.dtype.size() as i16 * 8;
        let file = [nii_header(DIMS, c.nii_code, bits, slope, inter), c.data.clone()].concat();
        for (ext, bytes) in [("nii", file.clone()), ("nii.gz", gzip(&file))] {
            let p = dir.join(format!("{}-{slope}.{ext}", c.tag));
            std::fs::write(&p, bytes).unwrap();
            let o = LoadOptions::default();
            let g = nifti::load(&p, &o).unwrap().volume.geometry().to_owned();
            let (s, i) = if slope == 0.0 { (1.0, 0.0) } else { (slope as f64, inter as f64) };
            let want = before::decode_scaled(&c.data, c.dtype, c.endian, DIMS, g, s, i).unwrap();
            check_chunked(&format!("nifti {ext} {slope} {}", c.tag), &|| nifti::load(&p, &o), &want);
        }
    }
}

/// MetaImage: `.mha` raw and zlib, `.mhd` + a data file.
fn metaimage_streams(dir: &Path, c: &Case) {
    let (tag, met, data) = (&c.tag, c.met, &c.data);
    let msb = if c.endian == Endian::Big { "True" } else { "False" };
    let mhd = |compressed: Option<usize>, file: &str| {
        format!(
            "ObjectType = Image\nNDims = 3\nDimSize = 7 5 3\nElementSpacing = 0.5 0.75 1.25\nBinaryData = True\n\
             BinaryDataByteOrderMSB = {msb}\nCompressedData = {}\n{}ElementType = {met}\nElementDataFile = {file}\n",
            if compressed.is_some() { "True" } else { "False" },
            compressed.map(|c| format!("CompressedDataSize = {c}\n")).unwrap_or_default()
        )
    };
    let z = zlib(data);
    std::fs::write(dir.join(format!("{tag}.zraw")), &z).unwrap();
    std::fs::write(dir.join(format!("{tag}.img")), data).unwrap();
    let files = [
        (format!("{tag}.mha"), [mhd(None, "LOCAL").into_bytes(), data.clone()].concat()),
        (
            format!("{tag}-z.mha"),
            [mhd(Some(z.len()), "LOCAL").into_bytes(), z.clone()].concat(),
        ),
        (format!("{tag}-z.mhd"), mhd(Some(z.len()), &format!("{tag}.zraw")).into_bytes()),
        (format!("{tag}.mhd"), mhd(None, &format!("{tag}.img")).into_bytes()),
    ];
    for (name, bytes) in files {
        let p = dir.join(&name);
        std::fs::write(&p, bytes).unwrap();
        let o = LoadOptions::default();
        let g = metaimage::load(&p, &o).unwrap().volume.geometry().to_owned();
        let want = before::decode_scaled(data, c.dtype, c.endian, DIMS, g, 1.0, 0.0).unwrap();
        check_chunked(&format!("{name} {tag}"), &|| metaimage::load(&p, &o), &want);
    }
}
