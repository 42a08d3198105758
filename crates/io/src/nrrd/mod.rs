//! NRRD (teem's "nearly raw raster data", versions NRRD0001–NRRD0005):
//! reader for scalar 3-D volumes, and an attached gzip writer.
//!
//! Hand-written: no maintained Rust crate reads NRRD. The header is a few
//! dozen `field: value` lines, so parsing it here costs less than a
//! dependency and keeps every check in our hands.
//!
//! Reads: attached (`.nrrd`) and detached (`.nhdr` + `data file`) headers;
//! every NRRD spelling of the eight element types in [`DType`]; `raw`,
//! `gzip`/`gz` (also zlib-wrapped), `ascii`/`text`/`txt` and `hex`
//! encodings; `space` (LPS, RAS, LAS, scanner-xyz, 3D-right-handed),
//! `space directions`, `space origin`, `spacings`, `byte skip` (including
//! `-1`), `line skip`, `kinds`, `measurement frame` (recorded in the notes:
//! it applies to vector values, not scalars) and `content`. A 4-D file is
//! read when its one non-spatial axis has a single sample.
//!
//! Refuses with [`ErrorKind::Unsupported`] naming the feature: bzip2 and
//! other encodings, 64-bit integers, `block`, `data file: LIST` and
//! multi-file patterns, 4-D spaces, and 4-D data with more than one sample on
//! the extra axis.
//!
//! Invariants: every header field is checked before it sizes anything;
//! dims pass [`check_dims`] before any allocation; raw data is checked
//! against the real file size, and compressed data is decompressed through
//! `take(expected)` plus a one-byte probe, so a lying header or a gzip bomb
//! cannot make us allocate more than the volume the header describes (nor
//! reserve more than the compressed bytes can inflate to). Raw and gzip
//! data are streamed in chunks straight into the volume's samples
//! (`crates/io/src/stream.rs`): the peak is the volume plus one chunk (wide types
//! read, or decompress, the data twice). ASCII and hex text is read whole
//! and decoded to bytes first (a text volume is small). Geometry comes out
//! in LPS: RAS (and LAS) directions and origin are converted by negating x
//! and y (x).

use std::fmt::Write as _;
use std::fs::File;
use std::io::{self, BufRead, BufReader, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use brickcast_core::math::{Mat3, Vec3};
use brickcast_core::volume::check_dims;
use brickcast_core::{Geometry, ValueMapping, Volume};
use flate2::bufread::{GzDecoder, ZlibDecoder};
use flate2::write::GzEncoder;
use flate2::Compression;

use crate::atomic::write_atomic;
use crate::error::{Error, ErrorKind};
use crate::nifti::DEFLATE_MAX_RATIO;
use crate::raw::{check_span, data_bytes, stream_span, DType, Endian};
use crate::stream::{self, Sink, Values};
use crate::{Loaded, SourceInfo};

/// Longest header we read: real headers are under 4 KiB; this bounds the
/// work on a file that is not NRRD at all.
const MAX_HEADER_BYTES: u64 = 1 << 20;
/// Key/value pairs the writer uses to record a non-trivial value mapping
/// on `ushort` data, so brickcast reads back exactly what it wrote.
const KEY_SCALE: &str = "brickcast_value_scale";
const KEY_OFFSET: &str = "brickcast_value_offset";

/// Loads a NRRD file (`.nrrd`, or a detached `.nhdr` header).
pub fn load(path: &Path) -> Result<Loaded, Error> {
    let raw = read_header(path)?;
    let h = Header::parse(path, &raw)?;
    let plan = h.plan(path)?;

    let (source, base) = match &h.data_file {
        Some(name) => (DataSource::detached(path, name)?, 0),
        None => match raw.data_offset {
            Some(off) => (DataSource::attached(path), off),
            None => {
                return Err(Error::invalid(
                    path,
                    "the header has no blank line after it (attached data) and no 'data file' field (detached data)",
                ))
            }
        },
    };

    let expected = data_bytes(plan.voxels, h.dtype);
    let mut notes = plan.notes;

    // The text decoder produces little-endian bytes; hex and binary data are
    // in the header's byte order.
    let endian = match h.encoding {
        Encoding::Ascii => Endian::Little,
        _ => h.endian.unwrap_or_default(),
    };
    // Its note follows the data's notes, as before streaming.
    let mut mapping_notes = Vec::new();
    let values = match h.brickcast_mapping(&mut mapping_notes) {
        Some(mapping) => Values::Stored(mapping),
        None => Values::Plain,
    };
    let decode = |reserve: usize, pass: &mut dyn FnMut(&mut Sink<'_>) -> Result<(), Error>| {
        stream::decode(h.dtype, endian, plan.dims, plan.geometry, values, reserve, pass).map_err(|e| e.at(path))
    };
    let volume = match h.encoding {
        Encoding::Ascii | Encoding::Hex => {
            let bytes = source.read_text(&h, base, expected)?;
            decode(plan.voxels, &mut |sink| {
                stream::feed(&bytes, sink);
                Ok(())
            })?
        }
        Encoding::Raw | Encoding::Gzip => {
            // Notes from the first pass only (wide types stream the data twice).
            let mut first = true;
            let reserve = source.reserve(&h, base, plan.voxels)?;
            decode(reserve, &mut |sink| {
                let mut scratch = Vec::new();
                let pass_notes = if std::mem::take(&mut first) { &mut notes } else { &mut scratch };
                source.stream(&h, base, expected, pass_notes, sink)
            })?
        }
    };
    notes.extend(mapping_notes);

    Ok(Loaded {
        volume,
        info: SourceInfo {
            format: "nrrd".into(),
            dtype: h.dtype.name().into(),
            modality: None,
            description: h.content.clone(),
            has_patient_orientation: h.space.is_some(),
            notes,
        },
    })
}

/// True when `path` starts with the NRRD magic (`NRRD000`), for files whose
/// extension says nothing. Any read error is simply "no".
pub fn has_magic(path: &Path) -> bool {
    let mut magic = [0u8; 7];
    File::open(path)
        .and_then(|mut f| f.read_exact(&mut magic))
        .is_ok_and(|()| &magic == b"NRRD000")
}

/// Writes `volume` as an attached, gzip-encoded NRRD0004 in LPS, atomically.
///
/// Element type: `short` holding the data values when the mapping is
/// integral with scale 1 and the values fit in i16 (CT in HU: Slicer, ITK
/// and teem read the HU directly); otherwise `ushort` holding the stored
/// values, with any non-identity mapping recorded as the key/value pairs
/// `brickcast_value_scale:=` and `brickcast_value_offset:=` (other readers
/// see the stored values). [`load`] reads either back to the same data
/// values and geometry; for [`ValueMapping::SIGNED16`], identity and
/// recorded mappings also to the same stored values.
pub fn write(path: &Path, volume: &Volume) -> Result<(), Error> {
    let sample = SampleKind::for_volume(volume);
    let header = header_text(volume, sample);
    let data = volume.data();
    write_atomic(path, |w| {
        w.write_all(header.as_bytes())?;
        // Level 1: CT volumes compress about as well at level 1 as at 6,
        // several times faster.
        let mut gz = GzEncoder::new(&mut *w, Compression::fast());
        const CHUNK: usize = 1 << 16;
        let mut buf = Vec::with_capacity(CHUNK * 2);
        for chunk in data.chunks(CHUNK) {
            buf.clear();
            match sample {
                SampleKind::Short { offset } => {
                    // In range by construction (SampleKind::for_volume checked it).
                    chunk
                        .iter()
                        .for_each(|&s| buf.extend_from_slice(&((s as i32 + offset) as i16).to_le_bytes()))
                }
                SampleKind::UShort { .. } => chunk.iter().for_each(|&s| buf.extend_from_slice(&s.to_le_bytes())),
            }
            gz.write_all(&buf)?;
        }
        gz.finish()?;
        Ok(())
    })
}

// ---------------------------------------------------------------------------
// Writer helpers

/// How the writer stores samples.
#[derive(Clone, Copy, Debug)]
enum SampleKind {
    /// `short` data values: `value = stored + offset`.
    Short { offset: i32 },
    /// `ushort` stored values, with the mapping to record (None for identity).
    UShort { mapping: Option<ValueMapping> },
}

impl SampleKind {
    fn for_volume(v: &Volume) -> SampleKind {
        let m = v.mapping();
        if m == ValueMapping::IDENTITY {
            return SampleKind::UShort { mapping: None };
        }
        let (lo, hi) = v.value_range();
        let integral = m.scale == 1.0 && m.offset.fract() == 0.0 && m.offset.abs() <= 65536.0;
        if integral && lo >= i16::MIN as f64 && hi <= i16::MAX as f64 {
            SampleKind::Short { offset: m.offset as i32 }
        } else {
            SampleKind::UShort { mapping: Some(m) }
        }
    }
}

fn header_text(volume: &Volume, sample: SampleKind) -> String {
    let g = volume.geometry();
    let d = volume.dims();
    let vec3 = |v: [f64; 3]| format!("({},{},{})", v[0], v[1], v[2]);
    let dirs: Vec<String> = (0..3).map(|a| vec3((g.direction.col(a) * g.spacing[a]).to_array())).collect();
    let mut s = String::new();
    // `write!` to a String cannot fail.
    let _ = writeln!(s, "NRRD0004");
    let _ = writeln!(s, "# written by brickcast {}", env!("CARGO_PKG_VERSION"));
    let _ = writeln!(
        s,
        "type: {}",
        match sample {
            SampleKind::Short { .. } => "short",
            SampleKind::UShort { .. } => "ushort",
        }
    );
    let _ = writeln!(s, "dimension: 3");
    let _ = writeln!(s, "space: left-posterior-superior");
    let _ = writeln!(s, "sizes: {} {} {}", d[0], d[1], d[2]);
    let _ = writeln!(s, "space directions: {}", dirs.join(" "));
    let _ = writeln!(s, "kinds: domain domain domain");
    let _ = writeln!(s, "endian: little");
    let _ = writeln!(s, "encoding: gzip");
    let _ = writeln!(s, "space origin: {}", vec3(g.origin));
    if let SampleKind::UShort { mapping: Some(m) } = sample {
        let _ = writeln!(s, "{KEY_SCALE}:={}", m.scale);
        let _ = writeln!(s, "{KEY_OFFSET}:={}", m.offset);
    }
    s.push('\n');
    s
}

// ---------------------------------------------------------------------------
// Header: lines

/// The header as read: field lines, key/value pairs, and where attached data
/// starts.
struct RawHeader {
    /// `(normalized name, value, 1-based line number)`.
    fields: Vec<(String, String, usize)>,
    keyvals: Vec<(String, String)>,
    /// Byte after the blank line ending the header; None when the file ended
    /// first (a detached header without a blank line).
    data_offset: Option<u64>,
}

fn read_header(path: &Path) -> Result<RawHeader, Error> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut r = BufReader::new(file);
    let mut line = Vec::new();
    let mut pos = 0u64;
    let mut header = RawHeader {
        fields: Vec::new(),
        keyvals: Vec::new(),
        data_offset: None,
    };
    for line_no in 1usize.. {
        line.clear();
        let n = (&mut r)
            .take((MAX_HEADER_BYTES + 1).saturating_sub(pos))
            .read_until(b'\n', &mut line)
            .map_err(|e| Error::io(path, e))?;
        if n == 0 {
            if line_no == 1 {
                return Err(Error::invalid(path, "the file is empty, not a NRRD file"));
            }
            break;
        }
        pos += n as u64;
        let complete = line.last() == Some(&b'\n');
        if line_no == 1 {
            check_magic(path, &line)?;
            continue;
        }
        if pos > MAX_HEADER_BYTES {
            return Err(Error::invalid(
                path,
                format!("no blank line ends the header within its first {MAX_HEADER_BYTES} bytes"),
            ));
        }
        let text = String::from_utf8_lossy(&line);
        let text = text.trim_end_matches(['\n', '\r']);
        if text.is_empty() {
            // A blank line ends the header; an empty last fragment ("\r" at
            // the end of the file) is just the end of a detached header.
            if complete {
                header.data_offset = Some(pos);
            }
            break;
        }
        parse_line(path, text, line_no, &mut header)?;
        if !complete {
            break;
        }
        // `data file: LIST`: the rest of the header is file names, not fields.
        if matches!(header.fields.last(), Some((n, v, _)) if n == "datafile" && v.split_whitespace().next() == Some("LIST")) {
            break;
        }
    }
    Ok(header)
}

fn check_magic(path: &Path, first: &[u8]) -> Result<(), Error> {
    let text = String::from_utf8_lossy(first);
    let text = text.trim_end_matches(['\n', '\r']);
    match text.strip_prefix("NRRD000") {
        Some("1" | "2" | "3" | "4" | "5") => Ok(()),
        Some(v) => Err(Error::unsupported(
            path,
            format!("NRRD version '000{v}' (this reader knows NRRD0001 to NRRD0005)"),
        )),
        None => {
            let shown: String = text.chars().take(16).collect();
            Err(Error::invalid(
                path,
                format!("not a NRRD file: it starts with '{}', not 'NRRD000'", shown.escape_debug()),
            ))
        }
    }
}

/// One header line: `# comment`, `field: value` or `key:=value`.
fn parse_line(path: &Path, text: &str, line_no: usize, h: &mut RawHeader) -> Result<(), Error> {
    if text.starts_with('#') {
        return Ok(());
    }
    // `then`, not `then_some`: `text.len() - 1` must not be evaluated for an
    // empty line (an overflow panic found by fuzzing, see fuzz/).
    let field_sep = text.find(": ").or_else(|| text.ends_with(':').then(|| text.len() - 1));
    let kv_sep = text.find(":=");
    match (field_sep, kv_sep) {
        (_, Some(k)) if field_sep.is_none_or(|f| k < f) => {
            h.keyvals.push((text[..k].to_string(), text[k + 2..].to_string()));
        }
        (Some(f), _) => {
            // Field names are matched without case or spaces ("data file" ==
            // "datafile", as teem accepts both spellings).
            let name: String = text[..f]
                .chars()
                .filter(|c| !c.is_whitespace())
                .collect::<String>()
                .to_ascii_lowercase();
            let value = text[f + 1..].trim().to_string();
            if h.fields.iter().any(|(n, _, _)| *n == name) {
                return Err(Error::invalid(
                    path,
                    format!("line {line_no}: field '{}' appears twice", &text[..f]),
                ));
            }
            h.fields.push((name, value, line_no));
        }
        _ => {
            let shown: String = text.chars().take(60).collect();
            return Err(Error::invalid(
                path,
                format!(
                    "line {line_no}: '{}' is not 'field: value', 'key:=value' or a comment",
                    shown.escape_debug()
                ),
            ));
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// Header: fields

#[derive(Clone, Copy, Debug, PartialEq)]
enum Encoding {
    Raw,
    Gzip,
    Ascii,
    Hex,
}

/// Patient-space conventions we convert to LPS.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Space {
    Lps,
    Ras,
    Las,
    ScannerXyz,
    RightHanded3d,
}

impl Space {
    /// Signs that take a vector in this space to LPS.
    fn to_lps(self) -> [f64; 3] {
        match self {
            Space::Ras => [-1.0, -1.0, 1.0],
            Space::Las => [-1.0, 1.0, 1.0],
            Space::Lps | Space::ScannerXyz | Space::RightHanded3d => [1.0; 3],
        }
    }
}

/// The parsed header fields brickcast uses.
struct Header {
    dtype: DType,
    sizes: Vec<usize>,
    endian: Option<Endian>,
    encoding: Encoding,
    space: Option<Space>,
    directions: Option<Vec<Option<[f64; 3]>>>,
    origin: Option<[f64; 3]>,
    spacings: Option<Vec<f64>>,
    kinds: Option<Vec<String>>,
    /// -1 means "the data are the last bytes of the file" (raw only).
    byte_skip: i64,
    line_skip: u64,
    data_file: Option<String>,
    content: Option<String>,
    keyvals: Vec<(String, String)>,
    notes: Vec<String>,
}

/// What the header says to build, after every cross-field check.
struct Plan {
    dims: [usize; 3],
    voxels: usize,
    geometry: Geometry,
    notes: Vec<String>,
}

impl Header {
    fn parse(path: &Path, raw: &RawHeader) -> Result<Header, Error> {
        let get = |name: &str| raw.fields.iter().find(|(n, _, _)| n == name).map(|(_, v, l)| (v.as_str(), *l));
        let inv = |line: usize, field: &str, msg: String| Error::invalid(path, format!("line {line}: '{field}': {msg}"));
        let mut notes = Vec::new();

        let (type_str, _) = get("type").ok_or_else(|| Error::invalid(path, "required field 'type' is missing"))?;
        let dtype = parse_type(path, type_str)?;

        let (dim_str, dim_line) = get("dimension").ok_or_else(|| Error::invalid(path, "required field 'dimension' is missing"))?;
        let dimension: usize = dim_str
            .parse()
            .map_err(|_| inv(dim_line, "dimension", format!("'{dim_str}' is not a whole number")))?;
        if dimension != 3 && dimension != 4 {
            return Err(Error::unsupported(
                path,
                format!("dimension {dimension} (brickcast reads 3-D volumes, or 4-D with one sample on the extra axis)"),
            ));
        }

        let (sizes_str, sizes_line) = get("sizes").ok_or_else(|| Error::invalid(path, "required field 'sizes' is missing"))?;
        let sizes = sizes_str
            .split_whitespace()
            .map(|t| t.parse::<usize>().ok().filter(|&s| s > 0).ok_or(t))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|t| inv(sizes_line, "sizes", format!("'{t}' is not a positive whole number")))?;
        if sizes.len() != dimension {
            return Err(inv(
                sizes_line,
                "sizes",
                format!("{} sizes given for dimension {dimension}", sizes.len()),
            ));
        }

        let (enc_str, _) = get("encoding").ok_or_else(|| Error::invalid(path, "required field 'encoding' is missing"))?;
        let encoding = parse_encoding(path, enc_str)?;

        let endian = match get("endian") {
            Some((e, line)) => Some(match e.to_ascii_lowercase().as_str() {
                "little" => Endian::Little,
                "big" => Endian::Big,
                _ => return Err(inv(line, "endian", format!("'{e}' is neither 'little' nor 'big'"))),
            }),
            None => None,
        };
        if endian.is_none() && dtype.size() > 1 && matches!(encoding, Encoding::Raw | Encoding::Gzip | Encoding::Hex) {
            return Err(Error::invalid(
                path,
                format!(
                    "required field 'endian' is missing ({}-byte type '{type_str}' with encoding '{enc_str}')",
                    dtype.size()
                ),
            ));
        }

        let space = match get("space") {
            Some((s, line)) => Some(parse_space(path, line, s)?),
            None => None,
        };
        let space_dim = match (get("spacedimension"), space) {
            (Some((s, line)), sp) => {
                let n: usize = s
                    .parse()
                    .map_err(|_| inv(line, "space dimension", format!("'{s}' is not a whole number")))?;
                if n != 3 {
                    return Err(Error::unsupported(path, format!("space dimension {n} (only 3-D spaces are read)")));
                }
                if sp.is_some() {
                    notes.push("both 'space' and 'space dimension' given; they agree".into());
                }
                Some(3)
            }
            (None, Some(_)) => Some(3),
            (None, None) => None,
        };
        match space {
            Some(Space::ScannerXyz) => notes.push("space 'scanner-xyz' read as LPS (DICOM patient coordinates)".into()),
            Some(Space::RightHanded3d) => notes.push("space '3D-right-handed' has no anatomical meaning; read as LPS".into()),
            _ => {}
        }

        let directions = match get("spacedirections") {
            Some((s, line)) => {
                if space_dim.is_none() {
                    return Err(inv(line, "space directions", "given without 'space' or 'space dimension'".into()));
                }
                let v = parse_vectors(s).map_err(|m| inv(line, "space directions", m))?;
                if v.len() != dimension {
                    return Err(inv(
                        line,
                        "space directions",
                        format!("{} entries for dimension {dimension}", v.len()),
                    ));
                }
                Some(v)
            }
            None => None,
        };
        let origin = match get("spaceorigin") {
            Some((s, line)) => {
                let v = parse_vectors(s).map_err(|m| inv(line, "space origin", m))?;
                match v.as_slice() {
                    [Some(o)] => Some(*o),
                    _ => return Err(inv(line, "space origin", format!("'{s}' is not one vector (x,y,z)"))),
                }
            }
            None => None,
        };
        let spacings = match get("spacings") {
            Some((s, line)) => {
                let v = s
                    .split_whitespace()
                    .map(|t| t.parse::<f64>().map_err(|_| t))
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|t| inv(line, "spacings", format!("'{t}' is not a number")))?;
                if v.len() != dimension {
                    return Err(inv(line, "spacings", format!("{} values for dimension {dimension}", v.len())));
                }
                Some(v)
            }
            None => None,
        };
        let kinds = match get("kinds") {
            Some((s, line)) => {
                let v: Vec<String> = s.split_whitespace().map(|k| k.to_ascii_lowercase()).collect();
                if v.len() != dimension {
                    return Err(inv(line, "kinds", format!("{} kinds for dimension {dimension}", v.len())));
                }
                Some(v)
            }
            None => None,
        };
        let byte_skip = match get("byteskip") {
            Some((s, line)) => {
                let b: i64 = s
                    .parse()
                    .ok()
                    .filter(|&b| b >= -1)
                    .ok_or_else(|| inv(line, "byte skip", format!("'{s}' is not a whole number ≥ -1")))?;
                if b == -1 && encoding != Encoding::Raw {
                    return Err(inv(line, "byte skip", "-1 is only allowed with encoding 'raw'".into()));
                }
                b
            }
            None => 0,
        };
        let line_skip = match get("lineskip") {
            Some((s, line)) => s
                .parse()
                .map_err(|_| inv(line, "line skip", format!("'{s}' is not a whole number ≥ 0")))?,
            None => 0,
        };
        let data_file = match get("datafile") {
            Some((s, line)) => {
                let first = s.split_whitespace().next().unwrap_or("");
                if first == "LIST" {
                    return Err(Error::unsupported(path, "'data file: LIST' (data split over several files)"));
                }
                if s.contains('%') && s.split_whitespace().count() >= 4 {
                    return Err(Error::unsupported(
                        path,
                        format!("'data file: {s}' (data split over several numbered files)"),
                    ));
                }
                if s.is_empty() {
                    return Err(inv(line, "data file", "empty file name".into()));
                }
                Some(s.to_string())
            }
            None => None,
        };
        if let Some((s, line)) = get("measurementframe") {
            let v = parse_vectors(s).map_err(|m| inv(line, "measurement frame", m))?;
            if v.len() != 3 || v.iter().any(|c| c.is_none()) {
                return Err(inv(line, "measurement frame", format!("'{s}' is not three vectors")));
            }
            notes.push(format!(
                "measurement frame {s} recorded; it applies to vector and tensor values, not to this scalar volume"
            ));
        }
        if let Some((s, _)) = get("spaceunits") {
            let units: Vec<&str> = s.split_whitespace().map(|u| u.trim_matches('"')).collect();
            if units.iter().any(|u| *u != "mm" && *u != "millimeters" && *u != "millimetres") {
                notes.push(format!("space units {s} read as millimetres"));
            }
        }
        let content = get("content").map(|(s, _)| s.to_string()).filter(|s| !s.is_empty());

        for (name, _, line) in &raw.fields {
            if !KNOWN_FIELDS.contains(&name.as_str()) {
                notes.push(format!("line {line}: unknown field '{name}' ignored"));
            }
        }

        Ok(Header {
            dtype,
            sizes,
            endian,
            encoding,
            space,
            directions,
            origin,
            spacings,
            kinds,
            byte_skip,
            line_skip,
            data_file,
            content,
            keyvals: raw.keyvals.clone(),
            notes,
        })
    }

    /// Picks the three spatial axes, checks dims, and derives the LPS geometry.
    fn plan(&self, path: &Path) -> Result<Plan, Error> {
        let mut notes = self.notes.clone();
        let spatial = self.spatial_axes(path)?;
        let dims = [self.sizes[spatial[0]], self.sizes[spatial[1]], self.sizes[spatial[2]]];
        // Before anything is sized from the header.
        let voxels = check_dims(dims).map_err(|e| Error::new(path, ErrorKind::Volume(e)))?;

        let flip = self.space.map(Space::to_lps).unwrap_or([1.0; 3]);
        let to_lps = |v: [f64; 3]| [v[0] * flip[0], v[1] * flip[1], v[2] * flip[2]];
        let mut spacing = [1.0; 3];
        let mut cols = [Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.0, 0.0, 1.0)];
        match &self.directions {
            Some(dirs) => {
                for (c, &axis) in spatial.iter().enumerate() {
                    // spatial_axes only picks axes whose direction is a vector.
                    let v = dirs[axis].ok_or_else(|| Error::invalid(path, format!("axis {axis} has no space direction")))?;
                    let len = Vec3::from_array(v).length();
                    if !len.is_finite() || len <= 0.0 {
                        return Err(Error::invalid(
                            path,
                            format!(
                                "space direction of axis {axis} is ({},{},{}): its length (the spacing) must be finite and > 0",
                                v[0], v[1], v[2]
                            ),
                        ));
                    }
                    spacing[c] = len;
                    let d = to_lps(v);
                    cols[c] = Vec3::new(d[0] / len, d[1] / len, d[2] / len);
                }
                if self.spacings.is_some() {
                    notes.push("'spacings' ignored: 'space directions' gives the spacing".into());
                }
            }
            None => {
                match &self.spacings {
                    Some(sp) => {
                        for (c, &axis) in spatial.iter().enumerate() {
                            let s = sp[axis];
                            if !s.is_finite() || s <= 0.0 {
                                return Err(Error::invalid(
                                    path,
                                    format!("'spacings': axis {axis} has spacing {s}; it must be finite and > 0"),
                                ));
                            }
                            spacing[c] = s;
                        }
                    }
                    None => notes.push("no 'space directions' or 'spacings': spacing 1 mm assumed".into()),
                }
                // Axis-aligned in the named space.
                for (c, col) in cols.iter_mut().enumerate() {
                    let mut e = [0.0; 3];
                    e[c] = 1.0;
                    *col = Vec3::from_array(to_lps(e));
                }
            }
        }
        let origin = match self.origin {
            Some(o) => to_lps(o),
            None => {
                if self.space.is_some() {
                    notes.push("no 'space origin': origin 0 assumed".into());
                }
                [0.0; 3]
            }
        };
        if let Some(s) = self.space {
            if s == Space::Ras || s == Space::Las {
                notes.push(format!("converted from {s:?} to LPS"));
            }
        }
        let geometry = Geometry {
            spacing,
            origin,
            direction: Mat3::from_cols(cols[0], cols[1], cols[2]),
        };
        geometry.validate().map_err(|e| Error::new(path, ErrorKind::Volume(e)))?;
        Ok(Plan {
            dims,
            voxels,
            geometry,
            notes,
        })
    }

    /// The three axes that span space, in file order. With dimension 4 the
    /// remaining axis must hold a single sample (its layout then equals the
    /// 3-D one).
    fn spatial_axes(&self, path: &Path) -> Result<[usize; 3], Error> {
        let dimension = self.sizes.len();
        let by_kind: Option<Vec<bool>> = self.kinds.as_ref().map(|k| k.iter().map(|k| !is_non_spatial_kind(k)).collect());
        let is_spatial: Vec<bool> = match (&self.directions, by_kind) {
            (Some(dirs), _) => dirs.iter().map(Option::is_some).collect(),
            (None, Some(v)) if dimension == 3 || v.iter().filter(|&&s| s).count() == 3 => v,
            // 4-D without telling kinds: the extra axis is a leading or
            // trailing singleton.
            _ if dimension == 3 => vec![true; 3],
            _ if self.sizes[0] == 1 => vec![false, true, true, true],
            _ => vec![true, true, true, false],
        };
        let axes: Vec<usize> = (0..dimension).filter(|&a| is_spatial[a]).collect();
        let extra: Vec<usize> = (0..dimension).filter(|&a| !is_spatial[a]).collect();
        if axes.len() != 3 {
            let why = if self.directions.is_some() {
                "space directions"
            } else {
                "sizes and kinds"
            };
            return Err(Error::unsupported(
                path,
                format!(
                    "{} spatial axes by its {why} (sizes {:?}); brickcast reads scalar 3-D volumes",
                    axes.len(),
                    self.sizes
                ),
            ));
        }
        for &a in &extra {
            if self.sizes[a] != 1 {
                let kind = self.kinds.as_ref().map(|k| format!(" (kind '{}')", k[a])).unwrap_or_default();
                return Err(Error::unsupported(
                    path,
                    format!(
                        "axis {a}{kind} holds {} samples per voxel: multi-component or 4-D data (sizes {:?}); only scalar volumes are read",
                        self.sizes[a], self.sizes
                    ),
                ));
            }
        }
        Ok([axes[0], axes[1], axes[2]])
    }

    /// The mapping brickcast's writer recorded on `ushort` data, if any.
    fn brickcast_mapping(&self, notes: &mut Vec<String>) -> Option<ValueMapping> {
        let get = |k: &str| {
            self.keyvals
                .iter()
                .find(|(key, _)| key == k)
                .and_then(|(_, v)| v.trim().parse::<f64>().ok())
        };
        let (scale, offset) = (get(KEY_SCALE)?, get(KEY_OFFSET)?);
        let ok = self.dtype == DType::U16 && scale.is_finite() && scale != 0.0 && offset.is_finite();
        if ok {
            notes.push(format!("value = stored × {scale} + {offset} (brickcast value mapping)"));
            Some(ValueMapping { scale, offset })
        } else {
            notes.push("brickcast value-mapping keys ignored: they need type ushort and a finite, non-zero scale".into());
            None
        }
    }
}

/// Normalized names (lowercase, no spaces) of the NRRD0005 fields.
const KNOWN_FIELDS: &[&str] = &[
    "type",
    "dimension",
    "sizes",
    "endian",
    "encoding",
    "space",
    "spacedimension",
    "spacedirections",
    "spaceorigin",
    "spaceunits",
    "spacings",
    "thicknesses",
    "axismins",
    "axismaxs",
    "axismin",
    "axismax",
    "centers",
    "centerings",
    "labels",
    "units",
    "kinds",
    "min",
    "max",
    "oldmin",
    "oldmax",
    "content",
    "sampleunits",
    "byteskip",
    "lineskip",
    "datafile",
    "measurementframe",
    "blocksize",
    "number",
];

/// Kinds that say an axis is not spatial ("vector", "RGB-color", "time",
/// "list", …). "domain", "space" and the unknown kinds "???" and "none" do not.
fn is_non_spatial_kind(k: &str) -> bool {
    !matches!(k, "domain" | "space" | "???" | "none")
}

/// Every NRRD spelling of the element types.
fn parse_type(path: &Path, s: &str) -> Result<DType, Error> {
    let t = s.split_whitespace().collect::<Vec<_>>().join(" ").to_ascii_lowercase();
    Ok(match t.as_str() {
        "signed char" | "int8" | "int8_t" | "char" => DType::I8,
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => DType::U8,
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => DType::I16,
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => DType::U16,
        "int" | "signed int" | "int32" | "int32_t" => DType::I32,
        "uint" | "unsigned int" | "uint32" | "uint32_t" => DType::U32,
        "float" => DType::F32,
        "double" => DType::F64,
        "longlong"
        | "long long"
        | "long long int"
        | "signed long long"
        | "signed long long int"
        | "int64"
        | "int64_t"
        | "ulonglong"
        | "unsigned long long"
        | "unsigned long long int"
        | "uint64"
        | "uint64_t" => {
            return Err(Error::unsupported(
                path,
                format!("type '{s}' (64-bit integers; convert to int32 or float)"),
            ))
        }
        "block" => return Err(Error::unsupported(path, "type 'block' (opaque blocks, not numbers)")),
        _ => return Err(Error::invalid(path, format!("unknown type '{s}'"))),
    })
}

fn parse_encoding(path: &Path, s: &str) -> Result<Encoding, Error> {
    Ok(match s.to_ascii_lowercase().as_str() {
        "raw" => Encoding::Raw,
        "gz" | "gzip" => Encoding::Gzip,
        "txt" | "text" | "ascii" => Encoding::Ascii,
        "hex" => Encoding::Hex,
        "bz2" | "bzip2" => {
            return Err(Error::unsupported(
                path,
                format!("encoding '{s}' (bzip2 is not built in); re-save as raw or gzip"),
            ))
        }
        "zrl" | "zstd" => return Err(Error::unsupported(path, format!("encoding '{s}'; re-save as raw or gzip"))),
        _ => return Err(Error::invalid(path, format!("unknown encoding '{s}'"))),
    })
}

fn parse_space(path: &Path, line: usize, s: &str) -> Result<Space, Error> {
    let t = s.to_ascii_lowercase();
    Ok(match t.as_str() {
        "left-posterior-superior" | "lps" => Space::Lps,
        "right-anterior-superior" | "ras" => Space::Ras,
        "left-anterior-superior" | "las" => Space::Las,
        "scanner-xyz" => Space::ScannerXyz,
        "3d-right-handed" => Space::RightHanded3d,
        _ if t.ends_with("-time") => {
            return Err(Error::unsupported(path, format!("space '{s}' (4-D space with time)")));
        }
        "3d-left-handed" => return Err(Error::unsupported(path, "space '3D-left-handed'")),
        _ => return Err(Error::invalid(path, format!("line {line}: unknown space '{s}'"))),
    })
}

/// Parses `(x,y,z) none (x,y,z)` into vectors and `None`s.
fn parse_vectors(s: &str) -> Result<Vec<Option<[f64; 3]>>, String> {
    let mut out = Vec::new();
    let mut rest = s.trim_start();
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("none") {
            out.push(None);
            rest = r.trim_start();
            continue;
        }
        let inner = rest
            .strip_prefix('(')
            .and_then(|r| r.find(')').map(|end| (&r[..end], &r[end + 1..])));
        let Some((inner, r)) = inner else {
            return Err(format!(
                "expected '(x,y,z)' or 'none' at '{}'",
                rest.chars().take(30).collect::<String>()
            ));
        };
        let comps = inner
            .split(',')
            .map(|c| c.trim().parse::<f64>().map_err(|_| format!("'{}' is not a number", c.trim())))
            .collect::<Result<Vec<_>, _>>()?;
        let v: [f64; 3] = comps
            .as_slice()
            .try_into()
            .map_err(|_| format!("'({inner})' has {} components, not 3", comps.len()))?;
        if v.iter().any(|c| !c.is_finite()) {
            return Err(format!("'({inner})' is not finite"));
        }
        out.push(Some(v));
        rest = r.trim_start();
    }
    Ok(out)
}

// ---------------------------------------------------------------------------
// Data

/// The file holding the samples: the header file itself, or a detached one.
struct DataSource {
    path: PathBuf,
    /// The header that named this file (detached data only).
    header: Option<PathBuf>,
}

impl DataSource {
    fn attached(path: &Path) -> Self {
        DataSource {
            path: path.to_path_buf(),
            header: None,
        }
    }

    fn detached(header: &Path, name: &str) -> Result<Self, Error> {
        let p = Path::new(name);
        let path = if p.is_absolute() {
            p.to_path_buf()
        } else {
            header.parent().unwrap_or(Path::new(".")).join(p)
        };
        if !path.is_file() {
            return Err(Error::invalid(
                header,
                format!("'data file: {name}' does not exist ({})", path.display()),
            ));
        }
        Ok(DataSource {
            path,
            header: Some(header.to_path_buf()),
        })
    }

    /// Appends which header named this file, for error messages.
    fn ctx(&self, msg: String) -> String {
        match &self.header {
            Some(h) => format!("{msg} (data file of {})", h.display()),
            None => msg,
        }
    }

    fn truncated(&self, msg: String) -> Error {
        Error::truncated(&self.path, self.ctx(msg))
    }

    fn invalid(&self, msg: String) -> Error {
        Error::invalid(&self.path, self.ctx(msg))
    }

    fn io(&self, e: io::Error) -> Error {
        Error::io(&self.path, e)
    }

    /// Opens the data file at `base` and skips `line skip` lines; returns the
    /// reader, where the data (or the byte skip before it) starts, and the
    /// file's length.
    fn open(&self, h: &Header, base: u64) -> Result<(BufReader<File>, u64, u64), Error> {
        let file_len = std::fs::metadata(&self.path).map_err(|e| self.io(e))?.len();
        let mut file = File::open(&self.path).map_err(|e| self.io(e))?;
        file.seek(SeekFrom::Start(base)).map_err(|e| self.io(e))?;
        let mut r = BufReader::new(file);
        let skipped = skip_lines(&mut r, h.line_skip).map_err(|e| self.io(e))?;
        let Some(skipped) = skipped else {
            return Err(self.truncated(format!("'line skip: {}' passes the end of the file", h.line_skip)));
        };
        Ok((r, base + skipped, file_len))
    }

    /// Samples to allocate before streaming: all of them for raw data (its
    /// span is checked against the file size first), at most what the
    /// compressed bytes could inflate to for gzip (the buffer grows if the
    /// ratio is real), so a lying header cannot size the allocation.
    fn reserve(&self, h: &Header, base: u64, voxels: usize) -> Result<usize, Error> {
        if h.encoding != Encoding::Gzip {
            return Ok(voxels);
        }
        let file_len = std::fs::metadata(&self.path).map_err(|e| self.io(e))?.len();
        let bound = file_len
            .saturating_sub(base)
            .saturating_mul(DEFLATE_MAX_RATIO)
            .saturating_add(1 << 16)
            / h.dtype.size() as u64;
        Ok(voxels.min(usize::try_from(bound).unwrap_or(usize::MAX)))
    }

    /// Streams exactly `expected` sample bytes, in file byte order (ASCII:
    /// little-endian), starting at `base` (+ line skip, + byte skip), to `sink`.
    fn stream(&self, h: &Header, base: u64, expected: u64, notes: &mut Vec<String>, sink: &mut Sink<'_>) -> Result<(), Error> {
        let (r, start, file_len) = self.open(h, base)?;
        let what = || format!("sizes {:?} of {}", h.sizes, h.dtype.name());
        match h.encoding {
            Encoding::Raw => {
                drop(r);
                let start = if h.byte_skip == -1 {
                    // The data are the last `expected` bytes of the file.
                    if expected > file_len - start {
                        return Err(self.truncated(format!(
                            "{} need {expected} bytes, but only {} follow the header ({file_len} bytes in all)",
                            what(),
                            file_len - start
                        )));
                    }
                    file_len - expected
                } else {
                    start.saturating_add(h.byte_skip as u64)
                };
                check_span(&self.path, start, expected, file_len, what).map_err(|e| match e.kind {
                    ErrorKind::Truncated(m) => self.truncated(m),
                    kind => Error { kind, ..e },
                })?;
                let trailing = file_len - start - expected;
                if trailing > 0 {
                    notes.push(format!("{trailing} bytes after the data were ignored"));
                }
                stream_span(&self.path, start, expected, sink)
            }
            Encoding::Gzip => self.stream_gzip(r, h.byte_skip as u64, expected, notes, sink),
            Encoding::Ascii | Encoding::Hex => {
                // `load` decodes text once itself; this keeps every encoding streamable.
                drop(r);
                let bytes = self.read_text(h, base, expected)?;
                stream::feed(&bytes, sink);
                Ok(())
            }
        }
    }

    /// Reads ASCII or hex data whole and decodes it to exactly `expected`
    /// bytes (little-endian for ASCII, the header's byte order for hex).
    fn read_text(&self, h: &Header, base: u64, expected: u64) -> Result<Vec<u8>, Error> {
        let (mut r, _, _) = self.open(h, base)?;
        let mut text = Vec::new();
        // Bounded by the real file size.
        r.read_to_end(&mut text).map_err(|e| self.io(e))?;
        let text = text.get(h.byte_skip as usize..).unwrap_or(&[]);
        if h.encoding == Encoding::Ascii {
            self.decode_ascii(text, h.dtype, expected)
        } else {
            self.decode_hex(text, expected)
        }
    }

    /// Decompresses exactly `expected` bytes (plus a one-byte probe) to
    /// `sink`, so a bomb cannot make us inflate more than the header's
    /// volume, and checks the length is exact.
    fn stream_gzip(
        &self,
        mut r: BufReader<File>,
        byte_skip: u64,
        expected: u64,
        notes: &mut Vec<String>,
        sink: &mut Sink<'_>,
    ) -> Result<(), Error> {
        let head = r.fill_buf().map_err(|e| self.io(e))?;
        if head.len() < 2 {
            return Err(self.truncated("the compressed data are missing or empty".into()));
        }
        // Teem writes gzip; some writers wrap the deflate stream in zlib instead.
        let zlib = head[0] == 0x78 && (u16::from(head[0]) << 8 | u16::from(head[1])) % 31 == 0;
        if zlib {
            return self.inflate(&mut ZlibDecoder::new(r), byte_skip, expected, sink);
        }
        let mut members = GzMembers {
            dec: Some(GzDecoder::new(r)),
            junk: false,
        };
        self.inflate(&mut members, byte_skip, expected, sink)?;
        if members.junk {
            notes.push("bytes after the last gzip member were ignored".into());
        }
        Ok(())
    }

    /// Skips `byte_skip` decompressed bytes, then streams exactly `expected`.
    fn inflate(&self, dec: &mut impl Read, byte_skip: u64, expected: u64, sink: &mut Sink<'_>) -> Result<(), Error> {
        let describe = |e: io::Error, got: u64| -> Error {
            match e.kind() {
                io::ErrorKind::UnexpectedEof => self.truncated(format!(
                    "the compressed stream ends early: {got} bytes decompressed, header promises {expected}"
                )),
                io::ErrorKind::InvalidInput | io::ErrorKind::InvalidData => {
                    self.invalid(format!("the compressed data are corrupt after {got} bytes: {e}"))
                }
                _ => self.io(e),
            }
        };
        if byte_skip > 0 {
            let skipped = io::copy(&mut dec.take(byte_skip), &mut io::sink()).map_err(|e| describe(e, 0))?;
            if skipped < byte_skip {
                return Err(self.truncated(format!(
                    "the data decompress to {skipped} bytes, fewer than 'byte skip: {byte_skip}'"
                )));
            }
        }
        let got = stream::pump(dec, expected, sink).map_err(|(e, got)| describe(e, got))?;
        if got < expected {
            return Err(self.truncated(format!("the compressed data decompress to {got} bytes, header promises {expected}")));
        }
        // One more byte tells "exactly as promised" from "more than promised"
        // without allocating for the excess; it also reads and checks the
        // stream's trailer (CRC and length).
        let mut probe = [0u8; 1];
        match dec.read(&mut probe) {
            Ok(0) => Ok(()),
            Ok(_) => Err(self.invalid(format!(
                "the compressed data decompress to more than the {expected} bytes the header promises"
            ))),
            Err(e) => Err(describe(e, got)),
        }
    }

    /// Whitespace- or comma-separated numbers, converted to little-endian
    /// bytes of `dtype` so the shared decoder applies.
    fn decode_ascii(&self, text: &[u8], dtype: DType, expected: u64) -> Result<Vec<u8>, Error> {
        let voxels = expected / dtype.size() as u64;
        // Each value takes at least one character and a separator: check
        // before allocating `expected` bytes.
        if (text.len() as u64) < (2 * voxels).saturating_sub(1) {
            return Err(self.truncated(format!(
                "{} bytes of text cannot hold the {voxels} values the header promises",
                text.len()
            )));
        }
        let text = String::from_utf8_lossy(text);
        let mut out = Vec::with_capacity(expected as usize);
        let mut count = 0u64;
        for tok in text.split(|c: char| c.is_whitespace() || c == ',').filter(|t| !t.is_empty()) {
            if count == voxels {
                return Err(self.invalid(format!("more than the {voxels} values the header promises")));
            }
            let bad = || self.invalid(format!("value {} '{tok}' is not a valid {}", count + 1, dtype.name()));
            match dtype {
                DType::F32 => out.extend_from_slice(&tok.parse::<f32>().map_err(|_| bad())?.to_le_bytes()),
                DType::F64 => out.extend_from_slice(&tok.parse::<f64>().map_err(|_| bad())?.to_le_bytes()),
                _ => {
                    let v = parse_int(tok).ok_or_else(bad)?;
                    let ok = match dtype {
                        DType::U8 => u8::try_from(v).map(|x| out.push(x)).is_ok(),
                        DType::I8 => i8::try_from(v).map(|x| out.push(x as u8)).is_ok(),
                        DType::U16 => u16::try_from(v).map(|x| out.extend_from_slice(&x.to_le_bytes())).is_ok(),
                        DType::I16 => i16::try_from(v).map(|x| out.extend_from_slice(&x.to_le_bytes())).is_ok(),
                        DType::U32 => u32::try_from(v).map(|x| out.extend_from_slice(&x.to_le_bytes())).is_ok(),
                        DType::I32 => i32::try_from(v).map(|x| out.extend_from_slice(&x.to_le_bytes())).is_ok(),
                        DType::F32 | DType::F64 => false,
                    };
                    if !ok {
                        return Err(bad());
                    }
                }
            }
            count += 1;
        }
        if count < voxels {
            return Err(self.truncated(format!("only {count} values of the {voxels} the header promises")));
        }
        Ok(out)
    }

    /// Two hex digits per byte, whitespace ignored.
    fn decode_hex(&self, text: &[u8], expected: u64) -> Result<Vec<u8>, Error> {
        if (text.len() as u64) < expected.saturating_mul(2) {
            return Err(self.truncated(format!(
                "{} bytes of hex text cannot hold the {expected} bytes the header promises",
                text.len()
            )));
        }
        let mut out = Vec::with_capacity(expected as usize);
        let mut high: Option<u8> = None;
        for (i, &c) in text.iter().enumerate() {
            if c.is_ascii_whitespace() {
                continue;
            }
            let nibble = (c as char).to_digit(16).ok_or_else(|| {
                self.invalid(format!(
                    "byte {i} of the hex data is '{}', not a hex digit",
                    (c as char).escape_debug()
                ))
            })? as u8;
            match high.take() {
                None => high = Some(nibble),
                Some(h) => {
                    if out.len() as u64 == expected {
                        return Err(self.invalid(format!("the hex data hold more than the {expected} bytes the header promises")));
                    }
                    out.push(h << 4 | nibble);
                }
            }
        }
        if (out.len() as u64) < expected || high.is_some() {
            return Err(self.truncated(format!("the hex data hold {} bytes, header promises {expected}", out.len())));
        }
        Ok(out)
    }
}

/// Concatenated gzip members read as one stream (RFC 1952 §2.2). Each
/// member's CRC and length are checked; bytes after the last member that do
/// not start another one are ignored, as zlib's `gzread` (and so teem) does,
/// and flagged in `junk`.
struct GzMembers {
    dec: Option<GzDecoder<BufReader<File>>>,
    junk: bool,
}

impl Read for GzMembers {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        loop {
            let Some(dec) = self.dec.as_mut() else { return Ok(0) };
            let n = dec.read(buf)?;
            if n > 0 || buf.is_empty() {
                return Ok(n);
            }
            // This member ended, verified. Another one may follow.
            let Some(dec) = self.dec.take() else { return Ok(0) };
            let mut input = dec.into_inner();
            let rest = input.fill_buf()?;
            if rest.starts_with(&[0x1f, 0x8b]) {
                self.dec = Some(GzDecoder::new(input));
            } else {
                self.junk = !rest.is_empty();
                return Ok(0);
            }
        }
    }
}

/// An integer token; also accepts an integral decimal such as `12.0`.
fn parse_int(tok: &str) -> Option<i64> {
    tok.parse::<i64>().ok().or_else(|| {
        let f = tok.parse::<f64>().ok()?;
        (f.is_finite() && f.fract() == 0.0 && f.abs() < 9.0e15).then_some(f as i64)
    })
}

/// Skips `n` lines; returns the bytes skipped, or None if the input ends
/// first. Never buffers more than one read's worth, however long a line.
fn skip_lines(r: &mut impl BufRead, n: u64) -> io::Result<Option<u64>> {
    let mut skipped = 0u64;
    let mut left = n;
    while left > 0 {
        let buf = r.fill_buf()?;
        if buf.is_empty() {
            return Ok(None);
        }
        let used = match buf.iter().position(|&b| b == b'\n') {
            Some(i) => {
                left -= 1;
                i + 1
            }
            None => buf.len(),
        };
        r.consume(used);
        skipped += used as u64;
    }
    Ok(Some(skipped))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vectors_parse_with_none_and_spaces() {
        let v = parse_vectors("none ( 1, 0,0) (0,-2.5,0)(0,0,3)").unwrap();
        assert_eq!(v, vec![None, Some([1.0, 0.0, 0.0]), Some([0.0, -2.5, 0.0]), Some([0.0, 0.0, 3.0])]);
        assert!(parse_vectors("(1,0)").is_err());
        assert!(parse_vectors("(1,0,nan)").is_err());
        assert!(parse_vectors("(1,0,0").is_err());
        assert!(parse_vectors("[1,0,0]").is_err());
    }

    #[test]
    fn every_type_spelling() {
        let p = Path::new("t.nrrd");
        for (s, d) in [
            ("short", DType::I16),
            ("signed short", DType::I16),
            ("short int", DType::I16),
            ("signed  short  int", DType::I16),
            ("int16", DType::I16),
            ("int16_t", DType::I16),
            ("ushort", DType::U16),
            ("unsigned short", DType::U16),
            ("unsigned short int", DType::U16),
            ("uint16_t", DType::U16),
            ("uchar", DType::U8),
            ("unsigned char", DType::U8),
            ("uint8", DType::U8),
            ("char", DType::I8),
            ("signed char", DType::I8),
            ("int8_t", DType::I8),
            ("int", DType::I32),
            ("signed int", DType::I32),
            ("uint", DType::U32),
            ("unsigned int", DType::U32),
            ("float", DType::F32),
            ("double", DType::F64),
        ] {
            assert_eq!(parse_type(p, s).unwrap(), d, "{s}");
        }
        let e = parse_type(p, "int64").unwrap_err();
        assert!(matches!(e.kind, ErrorKind::Unsupported(_)), "{e}");
        let e = parse_type(p, "quaternion").unwrap_err();
        assert!(matches!(e.kind, ErrorKind::Invalid(_)), "{e}");
    }

    #[test]
    fn skip_lines_counts_bytes() {
        let mut r = io::Cursor::new(b"ab\ncd\nrest".to_vec());
        assert_eq!(skip_lines(&mut r, 2).unwrap(), Some(6));
        let mut r = io::Cursor::new(b"ab\n".to_vec());
        assert_eq!(skip_lines(&mut r, 2).unwrap(), None);
    }

    #[test]
    fn sample_kind_choice() {
        let g = Geometry::default();
        let hu = Volume::from_i16([2, 2, 2], &[-1000, 0, 1, 2, 3, 4, 5, 3000], g).unwrap();
        assert!(matches!(SampleKind::for_volume(&hu), SampleKind::Short { offset: -32768 }));
        let u8v = Volume::from_u8([2, 2, 2], &[0, 1, 2, 3, 4, 5, 6, 255], g).unwrap();
        assert!(matches!(SampleKind::for_volume(&u8v), SampleKind::UShort { mapping: None }));
        let f = Volume::from_f32([2, 2, 2], &[0.0, 0.5, 1.0, 0.25, 0.75, 0.1, 0.2, 0.3], g).unwrap();
        assert!(matches!(SampleKind::for_volume(&f), SampleKind::UShort { mapping: Some(_) }));
        let wide = Volume::from_f64_values([2, 2, 2], &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 60000.0], g).unwrap();
        assert!(matches!(SampleKind::for_volume(&wide), SampleKind::UShort { mapping: None }));
        let big = Volume::from_f64_values([2, 2, 2], &[-1e5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, -9e4], g).unwrap();
        assert!(matches!(SampleKind::for_volume(&big), SampleKind::UShort { mapping: Some(_) }));
    }
}
