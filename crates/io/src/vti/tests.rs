//! `.vti` files built by hand in every encoding VTK writes, each error the
//! reader reports, and the writer's round trip.

use std::io::Write;
use std::path::{Path, PathBuf};

use brickcast_core::math::Mat3;
use brickcast_core::{Geometry, Volume};

use super::*;
use crate::oracle::{self as before, assert_same, values};
use crate::stream::with_chunk_bytes;
use crate::LoadOptions;

fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir()
        .join(format!("brickcast-vti-{}", std::process::id()))
        .join(test);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in bytes.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for i in 0..4 {
            s.push(if i <= c.len() {
                A[(n >> (18 - 6 * i) & 63) as usize] as char
            } else {
                '='
            });
        }
    }
    s
}

fn zlib(data: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(data).unwrap();
    e.finish().unwrap()
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Mode {
    Ascii,
    Binary,
    AppendedRaw,
    AppendedBase64,
}

/// How a test file is written.
#[derive(Clone, Debug)]
struct Spec {
    mode: Mode,
    dtype: DType,
    endian: Endian,
    word: Word,
    /// zlib block size in bytes, or None for no compression.
    block: Option<usize>,
    extent: [i64; 6],
    image_attrs: String,
}

impl Spec {
    fn new(mode: Mode, dtype: DType) -> Spec {
        Spec {
            mode,
            dtype,
            endian: Endian::Little,
            word: Word::U64,
            block: None,
            extent: [0, 4, 0, 2, 0, 6],
            image_attrs: String::new(),
        }
    }

    fn dims(&self) -> [usize; 3] {
        let e = self.extent;
        [(e[1] - e[0] + 1) as usize, (e[3] - e[2] + 1) as usize, (e[5] - e[4] + 1) as usize]
    }

    fn word(&self, v: u64) -> Vec<u8> {
        match (self.word, self.endian) {
            (Word::U32, Endian::Little) => (v as u32).to_le_bytes().to_vec(),
            (Word::U32, Endian::Big) => (v as u32).to_be_bytes().to_vec(),
            (Word::U64, Endian::Little) => v.to_le_bytes().to_vec(),
            (Word::U64, Endian::Big) => v.to_be_bytes().to_vec(),
        }
    }

    /// VTK's framing of `data`: (header, body).
    fn framed(&self, data: &[u8]) -> (Vec<u8>, Vec<u8>) {
        match self.block {
            None => (self.word(data.len() as u64), data.to_vec()),
            Some(b) => {
                let blocks: Vec<Vec<u8>> = data.chunks(b).map(zlib).collect();
                let last = data.len() % b;
                let mut h = [blocks.len() as u64, b as u64, last as u64].map(|w| self.word(w)).concat();
                blocks.iter().for_each(|c| h.extend(self.word(c.len() as u64)));
                (h, blocks.concat())
            }
        }
    }

    fn ascii(&self, data: &[u8]) -> String {
        let n = data.len() / self.dtype.size();
        let e = self.endian;
        (0..n)
            .map(|i| {
                let c = &data[i * self.dtype.size()..(i + 1) * self.dtype.size()];
                sample_text(c, self.dtype, e)
            })
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// The file, with `data` (samples in the spec's byte order) as the
    /// active scalars, after a 3-component array and before a cell array.
    fn file(&self, data: &[u8]) -> Vec<u8> {
        let e = self.extent.map(|x| x.to_string()).join(" ");
        let order = if self.endian == Endian::Big { "BigEndian" } else { "LittleEndian" };
        let header_type = if self.word == Word::U64 { "UInt64" } else { "UInt32" };
        let compressor = if self.block.is_some() {
            " compressor=\"vtkZLibDataCompressor\""
        } else {
            ""
        };
        let t = vtk_name(self.dtype);
        let (h, body) = self.framed(data);
        let (format, text, appended) = match self.mode {
            Mode::Ascii => ("ascii", self.ascii(data), None),
            Mode::Binary if self.block.is_some() => ("binary", format!("{}{}", base64(&h), base64(&body)), None),
            Mode::Binary => ("binary", base64(&[h, body].concat()), None),
            Mode::AppendedRaw => ("appended", String::new(), Some([h, body].concat())),
            Mode::AppendedBase64 if self.block.is_some() => (
                "appended",
                String::new(),
                Some(format!("{}{}", base64(&h), base64(&body)).into_bytes()),
            ),
            Mode::AppendedBase64 => ("appended", String::new(), Some(base64(&[h, body].concat()).into_bytes())),
        };
        // A vector array first: the reader must pass over it (its appended
        // bytes come before the scalars').
        let vector = [1u8; 12];
        let (vh, vb) = Spec {
            dtype: DType::U8,
            ..self.clone()
        }
        .framed(&vector);
        let vec_appended: Vec<u8> = match self.mode {
            Mode::AppendedBase64 if self.block.is_some() => format!("{}{}", base64(&vh), base64(&vb)).into_bytes(),
            Mode::AppendedBase64 => base64(&[vh.clone(), vb.clone()].concat()).into_bytes(),
            _ => [vh.clone(), vb.clone()].concat(),
        };
        let (vformat, vtext, offset) = match self.mode {
            Mode::Ascii => ("ascii", "1 1 1 1 1 1 1 1 1 1 1 1".to_string(), String::new()),
            Mode::Binary => ("binary", base64(&[vh, vb].concat()), String::new()),
            _ => ("appended", String::new(), format!(" offset=\"{}\"", vec_appended.len())),
        };
        let mut s = format!(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"{order}\" header_type=\"{header_type}\"{compressor}>\n\
             <ImageData WholeExtent=\"{e}\"{}>\n<Piece Extent=\"{e}\">\n<PointData Scalars=\"density\">\n\
             <DataArray type=\"UInt8\" Name=\"rgb\" NumberOfComponents=\"3\" format=\"{vformat}\"{}>\n{vtext}\n</DataArray>\n\
             <DataArray type=\"{t}\" Name=\"density\" format=\"{format}\"{offset}>\n  {text}\n  </DataArray>\n</PointData>\n\
             <CellData>\n<DataArray type=\"Float32\" Name=\"c\" format=\"ascii\">0</DataArray>\n</CellData>\n</Piece>\n</ImageData>\n",
            self.image_attrs,
            if matches!(self.mode, Mode::AppendedRaw | Mode::AppendedBase64) { " offset=\"0\"" } else { "" },
        )
        .into_bytes();
        if let Some(a) = appended {
            let enc = if self.mode == Mode::AppendedRaw { "raw" } else { "base64" };
            s.extend(format!("<AppendedData encoding=\"{enc}\">\n   _").bytes());
            s.extend(vec_appended);
            s.extend(a);
            s.extend(b"\n</AppendedData>\n");
        }
        s.extend(b"</VTKFile>\n");
        s
    }
}

/// One sample as VTK's ASCII writer prints it.
fn sample_text(c: &[u8], dtype: DType, endian: Endian) -> String {
    let mut le = c.to_vec();
    if endian == Endian::Big {
        le.reverse();
    }
    let b4 = || [le[0], le[1], le[2], le[3]];
    match dtype {
        DType::U8 => le[0].to_string(),
        DType::I8 => (le[0] as i8).to_string(),
        DType::U16 => u16::from_le_bytes([le[0], le[1]]).to_string(),
        DType::I16 => i16::from_le_bytes([le[0], le[1]]).to_string(),
        DType::U32 => u32::from_le_bytes(b4()).to_string(),
        DType::I32 => i32::from_le_bytes(b4()).to_string(),
        DType::F32 => f32::from_le_bytes(b4()).to_string(),
        DType::F64 => f64::from_le_bytes(le[..8].try_into().unwrap()).to_string(),
    }
}

fn write_file(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn every_encoding_reads_the_samples_the_raw_decoder_reads() {
    let dir = scratch("encodings");
    let mut n = 0;
    for mode in [Mode::Ascii, Mode::Binary, Mode::AppendedRaw, Mode::AppendedBase64] {
        for dtype in DType::ALL {
            for endian in [Endian::Little, Endian::Big] {
                for word in [Word::U32, Word::U64] {
                    for block in [None, Some(32), Some(1 << 15)] {
                        if mode == Mode::Ascii && (endian == Endian::Big || word == Word::U32 || block.is_some()) {
                            continue; // ASCII has no framing
                        }
                        let spec = Spec {
                            endian,
                            word,
                            block,
                            ..Spec::new(mode, dtype)
                        };
                        let dims = spec.dims();
                        let voxels = dims.iter().product();
                        let data = values(dtype, endian, voxels, false);
                        let p = write_file(&dir, &format!("f{n}.vti"), &spec.file(&data));
                        n += 1;
                        let want = before::decode_samples(&data, dtype, endian, dims, Geometry::default()).unwrap();
                        for chunk in [3, 1 << 20] {
                            let got = with_chunk_bytes(chunk, || load(&p)).unwrap_or_else(|e| panic!("{spec:?}: {e}"));
                            assert_same(&got.volume, &want, &format!("{spec:?} chunk {chunk}"));
                            assert_eq!(got.info.dtype, dtype.name());
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn geometry_extent_origin_spacing_direction() {
    let dir = scratch("geometry");
    let mut spec = Spec::new(Mode::AppendedRaw, DType::I16);
    spec.extent = [2, 6, -1, 1, 10, 16];
    spec.image_attrs = " Origin=\"10 -20 30.5\" Spacing=\"0.5 0.75 -1.25\" Direction=\"0 -1 0 1 0 0 0 0 1\"".into();
    let data = values(DType::I16, Endian::Little, 105, true);
    let p = write_file(&dir, "g.vti", &spec.file(&data));
    let l = load(&p).unwrap();
    let g = l.volume.geometry();
    assert_eq!(l.volume.dims(), [5, 3, 7]);
    assert_eq!(g.spacing, [0.5, 0.75, 1.25]);
    // Rows as written; the negative k spacing flips column 2.
    assert_eq!(g.direction.m, [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]);
    // Voxel 0 is extent index (2, -1, 10): Origin + D · (1, -0.75, -12.5).
    assert_eq!(g.origin, [10.0 + 0.75, -20.0 + 1.0, 30.5 - 12.5]);
    assert!(l.info.has_patient_orientation);
    // The world position of every voxel is VTK's.
    let vtk = |i: f64, j: f64, k: f64| {
        let idx = [(2.0 + i) * 0.5, (-1.0 + j) * 0.75, (10.0 + k) * -1.25];
        let d = Mat3 {
            m: [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
        };
        (Vec3::new(10.0, -20.0, 30.5) + d * Vec3::from_array(idx)).to_array()
    };
    assert_eq!(l.volume.world_from_index([4.0, 2.0, 6.0]).to_array(), vtk(4.0, 2.0, 6.0));
}

#[test]
fn the_first_scalar_array_without_scalars_attribute() {
    let dir = scratch("first");
    let spec = Spec::new(Mode::Binary, DType::U8);
    let data = values(DType::U8, Endian::Little, 105, true);
    let text = String::from_utf8(spec.file(&data)).unwrap().replace(" Scalars=\"density\"", "");
    let l = load(&write_file(&dir, "a.vti", text.as_bytes())).unwrap();
    assert_eq!(l.volume.data(), data.iter().map(|&b| b as u16).collect::<Vec<_>>());
    assert!(l.info.notes[0].contains("'density'"));
}

/// Loads `text` (a changed copy of a valid file) and returns the error.
fn error_of(dir: &Path, name: &str, bytes: &[u8]) -> String {
    let p = write_file(dir, name, bytes);
    let e = load(&p).err().unwrap_or_else(|| panic!("{name} loaded"));
    assert_eq!(e.path, p);
    e.to_string()
}

/// Refusals as (file name, binary file instead of ASCII, text replaced, by, what the error says).
const REFUSALS: &[(&str, bool, &str, &str, &str)] = &[
    ("type", false, "type=\"ImageData\"", "type=\"PolyData\"", "PolyData"),
    (
        "compressor",
        false,
        "header_type",
        "compressor=\"vtkLZ4DataCompressor\" header_type",
        "vtkLZ4DataCompressor",
    ),
    ("int64", false, "Int16", "Int64", "64-bit"),
    ("string", false, "Int16", "String", "type String"),
    ("scalars", false, "Scalars=\"density\"", "Scalars=\"rgb\"", "3 components"),
    ("missing", false, "Scalars=\"density\"", "Scalars=\"nope\"", "names no DataArray"),
    (
        "extent",
        false,
        "<Piece Extent=\"0 4 0 2 0 6\"",
        "<Piece Extent=\"0 4 0 2 0 5\"",
        "WholeExtent",
    ),
    ("backwards", false, "\"0 4 0 2 0 6\"", "\"4 0 0 2 0 6\"", "ends before it starts"),
    ("huge", false, "\"0 4 0 2 0 6\"", "\"0 99999999 0 99999999 0 6\"", "too large"),
    (
        "pieces",
        false,
        "</Piece>",
        "</Piece><Piece Extent=\"0 4 0 2 0 6\"></Piece>",
        "2 pieces",
    ),
    (
        "word",
        false,
        "format=\"ascii\">\n  ",
        "format=\"ascii\">\n  zero ",
        "value 1 'zero' is not a valid int16",
    ),
    ("spacing", false, "<ImageData ", "<ImageData Spacing=\"1 0 1\" ", "spacing"),
    (
        "spacing-n",
        false,
        "<ImageData ",
        "<ImageData Spacing=\"1 1\" ",
        "Spacing=\"1 1\" is not 3 numbers",
    ),
    (
        "direction",
        false,
        "<ImageData ",
        "<ImageData Direction=\"1 0 0 1 0 0 0 0 1\" ",
        "direction",
    ),
    ("xml", false, "</PointData>", "</Pointdata>", "XML"),
    ("format", false, "format=\"ascii\">\n  ", "format=\"hex\">\n  ", "format=\"hex\""),
    (
        "no-appended",
        false,
        "format=\"ascii\">\n  ",
        "format=\"appended\" offset=\"0\">\n  ",
        "no <AppendedData>",
    ),
    ("order", false, "LittleEndian", "MiddleEndian", "byte_order"),
    (
        "base64",
        true,
        "format=\"binary\">\n  ",
        "format=\"binary\">\n  A===",
        "misplaced '='",
    ),
    (
        "base64-cut",
        true,
        "\"density\" format=\"binary\">\n  ",
        "\"density\" format=\"binary\">\n  AAAA!",
        "truncated",
    ),
];

#[test]
fn every_refusal_names_the_file_and_the_problem() {
    let dir = scratch("errors");
    let data = values(DType::I16, Endian::Little, 105, true);
    let file = |mode| String::from_utf8_lossy(&Spec::new(mode, DType::I16).file(&data)).into_owned();
    let (ascii, binary) = (file(Mode::Ascii), file(Mode::Binary));
    let (a, b) = (ascii.find("<PointData").unwrap(), ascii.find("</PointData>").unwrap());
    let vectors = ascii
        .replace("Scalars=\"density\"", "")
        .replace("Name=\"density\"", "Name=\"density\" NumberOfComponents=\"2\"");
    let mut cases: Vec<(&str, String, &str)> = vec![
        ("cells", format!("{}<PointData>\n{}", &ascii[..a], &ascii[b..]), "CellData"),
        (
            "few",
            String::from_utf8(Spec::new(Mode::Ascii, DType::I16).file(&data[..208])).unwrap(),
            "only 104 values",
        ),
        ("vectors", vectors, "multi-component"),
    ];
    for &(name, bin, from, to, want) in REFUSALS {
        let base = if bin { &binary } else { &ascii };
        assert!(base.contains(from), "{name}");
        cases.push((name, base.replace(from, to), want));
    }
    for (name, text, want) in cases {
        let e = error_of(&dir, &format!("{name}.vti"), text.as_bytes());
        assert!(e.contains(want) && e.contains(&format!("{name}.vti")), "{name}: {e}");
    }
}

#[test]
fn lying_binary_headers_are_refused_before_allocation() {
    let dir = scratch("headers");
    let data = values(DType::I16, Endian::Little, 105, true);
    // Truncated appended raw data.
    let spec = Spec::new(Mode::AppendedRaw, DType::I16);
    let f = spec.file(&data);
    let cut = f.len() - 40;
    let e = error_of(&dir, "cut.vti", &f[..cut]);
    assert!(e.contains("truncated"), "{e}");
    // A byte count that is not the extents'.
    let mut s = String::from_utf8_lossy(&Spec::new(Mode::Binary, DType::I16).file(&data)).into_owned();
    let good = base64(&[Spec::new(Mode::Binary, DType::I16).word(210), data.clone()].concat());
    let bad = base64(&[Spec::new(Mode::Binary, DType::I16).word(1 << 40), data.clone()].concat());
    s = s.replace(&good, &bad);
    assert!(error_of(&dir, "count.vti", s.as_bytes()).contains("extents need 210"));
    // Compressed: blocks that inflate to less than their header says.
    let mut spec = Spec::new(Mode::AppendedRaw, DType::I16);
    spec.block = Some(64);
    let mut f = spec.file(&data);
    let start = find(&f, b"<AppendedData").unwrap() + "<AppendedData encoding=\"raw\">\n   _".len();
    let (vh, vb) = Spec {
        dtype: DType::U8,
        ..spec.clone()
    }
    .framed(&[1u8; 12]);
    let at = start + vh.len() + vb.len() + 3 * 8; // the scalars' first compressed size
    let (h, _) = spec.framed(&data);
    assert_eq!(&f[at..at + 8], &h[24..32]);
    // Declare the first block 2 bytes longer: the second starts 2 bytes late.
    let longer = spec.word(u64::from_le_bytes(h[24..32].try_into().unwrap()) + 2);
    f.splice(at..at + 8, longer);
    let e = error_of(&dir, "blocks.vti", &f);
    assert!(e.contains("block 1"), "{e}");
    // An offset past the end of the file.
    let f = String::from_utf8_lossy(&Spec::new(Mode::AppendedRaw, DType::I16).file(&data)).replace(
        "Name=\"density\" format=\"appended\" offset=\"",
        "Name=\"density\" format=\"appended\" offset=\"9999999",
    );
    assert!(error_of(&dir, "offset.vti", f.as_bytes()).contains("past the end"));
    // A zlib stream with junk: corrupt.
    let mut spec = Spec::new(Mode::AppendedRaw, DType::U8);
    spec.block = Some(1 << 15);
    let d8 = values(DType::U8, Endian::Little, 105, true);
    let mut f = spec.file(&d8);
    let n = f.len();
    f[n - 40] ^= 0xff;
    let e = error_of(&dir, "corrupt.vti", &f);
    assert!(e.contains("zlib") || e.contains("inflates"), "{e}");
}

#[test]
fn the_loader_finds_vti_by_extension_and_by_content() {
    let dir = scratch("detect");
    let data = values(DType::U16, Endian::Little, 105, true);
    let bytes = Spec::new(Mode::AppendedBase64, DType::U16).file(&data);
    for name in ["a.vti", "a.xml", "noext"] {
        let l = crate::load(&write_file(&dir, name, &bytes), &LoadOptions::default()).unwrap();
        assert_eq!(l.info.format, "vti", "{name}");
    }
    let opts = LoadOptions {
        frame: Some(1),
        ..Default::default()
    };
    assert!(crate::load(&dir.join("a.vti"), &opts).is_err());
}

fn geometry() -> Geometry {
    let (c, s) = (0.6f64, 0.8f64);
    Geometry {
        spacing: [0.7, 0.9, 1.3],
        origin: [-120.25, 33.5, 1e-3],
        direction: Mat3 {
            m: [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, -1.0]],
        },
    }
}

#[test]
fn brickcast_vti_brickcast_keeps_voxels_and_geometry() {
    let dir = scratch("roundtrip");
    let g = geometry();
    let dims = [37, 20, 9];
    let n: usize = dims.iter().product();
    let hu: Vec<i16> = (0..n).map(|i| ((i * 7919) % 4000) as i16 - 1024).collect();
    let u8s: Vec<u8> = (0..n).map(|i| (i % 251) as u8).collect();
    let floats: Vec<f32> = (0..n).map(|i| (i as f32 * 0.37).sin() * 3.5).collect();
    let wide: Vec<f64> = (0..n).map(|i| 100000.0 + (i % 3000) as f64).collect();
    let cases: Vec<(&str, Volume, Option<DType>, &str)> = vec![
        ("hu", Volume::from_i16(dims, &hu, g).unwrap(), None, "int16"),
        ("u8", Volume::from_u8(dims, &u8s, g).unwrap(), Some(DType::U8), "uint8"),
        ("u8-as-u16", Volume::from_u8(dims, &u8s, g).unwrap(), None, "uint16"),
        ("float", Volume::from_f32(dims, &floats, g).unwrap(), Some(DType::F32), "float64"),
        ("wide", Volume::from_f64_values(dims, &wide, g).unwrap(), Some(DType::U32), "uint32"),
    ];
    for (name, v, like, dtype) in cases {
        let p = dir.join(format!("{name}.vti"));
        write_as(&p, &v, like).unwrap();
        for chunk in [5, 1 << 20] {
            let back = with_chunk_bytes(chunk, || crate::load(&p, &LoadOptions::default())).unwrap();
            assert_eq!(back.info.dtype, dtype, "{name}");
            assert_eq!(back.volume.geometry(), v.geometry(), "{name}");
            assert_eq!(back.volume.dims(), dims);
            assert_eq!(back.volume.data(), v.data(), "{name}: stored values");
            let m = |x: &Volume| x.data().iter().map(|&s| x.mapping().to_value(s as f64)).collect::<Vec<f64>>();
            let (a, b) = (m(&back.volume), m(&v));
            let worst = a.iter().zip(&b).map(|(x, y)| (x - y).abs() / y.abs().max(1.0)).fold(0.0, f64::max);
            assert!(worst <= 1e-15, "{name}: values differ by {worst}");
            if name != "float" {
                assert_eq!(a, b, "{name}: values");
            }
        }
    }
}

#[test]
fn many_blocks_and_a_partial_last_block() {
    let dir = scratch("blocks");
    // 2.5 blocks of int16.
    let dims = [512, 512, 5];
    let n: usize = dims.iter().product();
    let hu: Vec<i16> = (0..n).map(|i| ((i * 31) % 3000) as i16 - 1000).collect();
    let v = Volume::from_i16(dims, &hu, geometry()).unwrap();
    let p = dir.join("big.vti");
    write(&p, &v).unwrap();
    let back = load(&p).unwrap();
    assert_eq!(back.volume.data(), v.data());
}
