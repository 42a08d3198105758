//! VTK XML ImageData (`.vti`, `<VTKFile type="ImageData">`): what VTK,
//! ParaView and PyVista write, in and out.
//!
//! Hand-written, not `vtkio`: that crate (0.6.3; 0.7 only as a release
//! candidate) reads `Direction` nowhere, parses the whole file through serde
//! into memory, and brings nom, quick-xml, lz4 and xz2 along; the subset of
//! the format an image needs is a page of XML and VTK's binary framing, so a
//! small reader keeps every check (and the streaming) in our hands, as the
//! NRRD reader does. `xml` reads the elements, `data` the encodings,
//! `write` writes.
//!
//! Reads: `format="ascii"`, `"binary"` (base64, inline) and `"appended"`
//! with `<AppendedData encoding="raw">` or `"base64"` and each array's
//! `offset`; `header_type="UInt32"` (the default, and all a version 0.1 file
//! has) or `"UInt64"`; `compressor="vtkZLibDataCompressor"` or none;
//! `byte_order` `LittleEndian`/`BigEndian`; `WholeExtent` and the one
//! `Piece`'s `Extent` (they must agree); `Origin`, `Spacing` (a negative
//! spacing flips that axis's direction) and `Direction` (VTK ≥ 9, 9 numbers
//! row-major: column c is axis c's world direction); of the `PointData`, the
//! array its `Scalars=` names, else the first one-component array; element
//! types Int8 (`Char`), UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64,
//! stored as every loader stores them (`stream::decode`).
//!
//! Refuses, naming the feature: other `VTKFile` types, several pieces, other
//! compressors (LZ4, LZMA), 64-bit integers and other types, multi-component
//! arrays, cell data.
//!
//! Geometry: voxel `(i, j, k)` of the array, i.e. extent index
//! `(x₀+i, y₀+j, z₀+k)`, is at `Origin + Direction · (Spacing ⊙ index)`.
//! VTK has no patient convention: its world coordinates are taken as they
//! are, as LPS millimetres — what ITK's VTK image IO and brickcast's
//! MetaImage loader do with the coordinates of their files (nothing is
//! flipped), so a volume written to `.mha` and `.vti` by ITK loads to the
//! same geometry both ways.
//!
//! Invariants: the XML before any appended data is parsed and every field
//! checked (extents against `check_dims`, each array header against the
//! extents × element size and the bytes present) before the volume is
//! allocated; appended data (raw or base64, compressed or not) are streamed
//! from the file in chunks, zlib blocks inflated one at a time through
//! `take(block size)`. Inline (ascii/binary) arrays are in the XML, which is
//! read whole: at most the file's size, as NRRD's text encodings.

mod data;
pub(crate) mod write;
mod xml;

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

use brickcast_core::math::{Mat3, Vec3};
use brickcast_core::volume::check_dims;
use brickcast_core::Geometry;

use crate::compress::inflate_bound;
use crate::error::{Error, ErrorKind};
use crate::loaded::{Loaded, SourceInfo};
use crate::sample::{decode_ascii, DType, Endian, TextError};
use crate::stream::{self, feed, Sink, Values};
use data::{base64_bound, read_header, stream_body, Base64, Body, DataError, Framing, Word};
use xml::Element;

pub use write::{write, write_as};

/// Bytes read per step while looking for `<AppendedData`.
const SCAN_CHUNK: usize = 1 << 20;
/// Longest `<AppendedData ...>` start tag and whitespace before its `_`.
const MAX_APPENDED_TAG: usize = 4096;

/// True when the first KiB of `path` holds `<VTKFile` (for files whose
/// extension says nothing). Any read error is simply "no".
pub fn has_magic(path: &Path) -> bool {
    let mut head = Vec::new();
    File::open(path).and_then(|f| f.take(1024).read_to_end(&mut head)).is_ok() && find(&head, b"<VTKFile").is_some()
}

/// Loads a `.vti` file.
pub fn load(path: &Path) -> Result<Loaded, Error> {
    let head = Head::read(path)?;
    let elements = xml::parse(&head.text).map_err(|m| Error::invalid(path, format!("XML: {m}")))?;
    let file = FileInfo::of(path, &elements)?;
    let image = Image::of(path, &elements, file.root)?;
    let array = Array::pick(path, &elements, image.piece)?;
    let mut notes = vec![format!("scalars: PointData array '{}' ({})", array.name, array.type_name)];
    if image.flipped {
        notes.push("negative Spacing: the axis direction is flipped instead".into());
    }
    let expected = image.voxels as u64 * array.dtype.size() as u64;
    let source = Source::of(path, &head, &file, &array, &elements[array.index], expected)?;
    let endian = if source.is_ascii() { Endian::Little } else { file.endian };
    let reserve = source.reserve(path, expected, array.dtype, image.voxels)?;
    let volume = stream::decode(
        array.dtype,
        endian,
        image.dims,
        image.geometry,
        Values::Plain,
        reserve,
        &mut |sink| source.stream(path, expected, sink),
    )
    .map_err(|e| e.at(path))?;
    Ok(Loaded {
        volume,
        info: SourceInfo {
            format: "vti".into(),
            dtype: array.dtype.name().into(),
            modality: None,
            description: None,
            has_patient_orientation: image.oriented,
            notes,
        },
    })
}

/// The text before any appended data, and where the appended data start.
struct Head {
    text: String,
    appended: Option<Appended>,
    file_len: u64,
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Encoding {
    Raw,
    Base64,
}

/// `<AppendedData encoding=…>`: its encoding, and the file offset of the
/// byte after its `_` (where each array's `offset` counts from).
#[derive(Clone, Copy, Debug)]
struct Appended {
    encoding: Encoding,
    start: u64,
}

impl Head {
    fn read(path: &Path) -> Result<Head, Error> {
        let mut f = File::open(path).map_err(|e| Error::io(path, e))?;
        let file_len = f.metadata().map_err(|e| Error::io(path, e))?.len();
        let mut buf = Vec::new();
        let needle = b"<AppendedData";
        let mut searched = 0;
        let found = loop {
            let n = (&mut f)
                .take(SCAN_CHUNK as u64)
                .read_to_end(&mut buf)
                .map_err(|e| Error::io(path, e))?;
            if let Some(i) = find(&buf[searched..], needle) {
                break Some(searched + i);
            }
            if n == 0 {
                break None;
            }
            searched = buf.len().saturating_sub(needle.len());
        };
        let appended = match found {
            Some(at) => {
                if buf.len() < at + MAX_APPENDED_TAG {
                    (&mut f)
                        .take((at + MAX_APPENDED_TAG - buf.len()) as u64)
                        .read_to_end(&mut buf)
                        .map_err(|e| Error::io(path, e))?;
                }
                let a = appended_tag(&buf[at..(at + MAX_APPENDED_TAG).min(buf.len())])
                    .map(|(encoding, start)| Appended {
                        encoding,
                        start: (at + start) as u64,
                    })
                    .map_err(|m| Error::invalid(path, m))?;
                buf.truncate(at);
                Some(a)
            }
            None => None,
        };
        let text = String::from_utf8(buf).map_err(|e| {
            Error::invalid(
                path,
                format!(
                    "byte {} of the XML is not UTF-8 text (is this a VTK XML file?)",
                    e.utf8_error().valid_up_to()
                ),
            )
        })?;
        Ok(Head { text, appended, file_len })
    }
}

/// The encoding of an `<AppendedData …>` tag at the start of `b`, and the
/// offset of the byte after the `_` that follows it.
fn appended_tag(b: &[u8]) -> Result<(Encoding, usize), String> {
    let end = b.iter().position(|&c| c == b'>').ok_or("the <AppendedData> tag does not end")?;
    let tag = std::str::from_utf8(&b[..=end]).map_err(|_| "the <AppendedData> tag is not text")?;
    let el = xml::parse(tag)?;
    let encoding = match el.first().and_then(|e| e.attr("encoding")) {
        Some("raw") => Encoding::Raw,
        Some("base64") => Encoding::Base64,
        Some(other) => return Err(format!("AppendedData encoding=\"{other}\" (raw or base64 are read)")),
        None => return Err("AppendedData has no encoding".into()),
    };
    let underscore = b[end + 1..]
        .iter()
        .position(|c| !c.is_ascii_whitespace())
        .map(|i| end + 1 + i)
        .filter(|&i| b[i] == b'_')
        .ok_or("AppendedData: no '_' before the data")?;
    Ok((encoding, underscore + 1))
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// What `<VTKFile>` says about every array.
struct FileInfo {
    root: usize,
    endian: Endian,
    word: Word,
    zlib: bool,
}

impl FileInfo {
    fn of(path: &Path, els: &[Element]) -> Result<FileInfo, Error> {
        let root = els
            .iter()
            .position(|e| e.parent.is_none() && e.name == "VTKFile")
            .ok_or_else(|| Error::invalid(path, "no <VTKFile> element (is this a VTK XML file?)"))?;
        let r = &els[root];
        match r.attr("type") {
            Some("ImageData") => {}
            Some(t) => {
                return Err(Error::unsupported(
                    path,
                    format!("VTKFile type=\"{t}\" (only ImageData, .vti, is read)"),
                ))
            }
            None => return Err(Error::invalid(path, "VTKFile has no type")),
        }
        let endian = match r.attr("byte_order") {
            Some("LittleEndian") | None => Endian::Little,
            Some("BigEndian") => Endian::Big,
            Some(o) => return Err(Error::invalid(path, format!("byte_order=\"{o}\" (LittleEndian or BigEndian)"))),
        };
        let word = match r.attr("header_type") {
            Some("UInt32") | None => Word::U32,
            Some("UInt64") => Word::U64,
            Some(t) => return Err(Error::invalid(path, format!("header_type=\"{t}\" (UInt32 or UInt64)"))),
        };
        let zlib = match r.attr("compressor") {
            None | Some("") => false,
            Some("vtkZLibDataCompressor") => true,
            Some(c) => {
                return Err(Error::unsupported(
                    path,
                    format!("compressor=\"{c}\" (only vtkZLibDataCompressor; write with zlib or no compression)"),
                ))
            }
        };
        Ok(FileInfo { root, endian, word, zlib })
    }
}

fn children<'a>(els: &'a [Element], parent: usize, name: &'a str) -> impl Iterator<Item = usize> + 'a {
    (parent + 1..els.len()).filter(move |&i| els[i].parent == Some(parent) && els[i].name == name)
}

/// The one child `name` of `parent`.
fn only_child(path: &Path, els: &[Element], parent: usize, name: &str) -> Result<usize, Error> {
    let found: Vec<usize> = children(els, parent, name).collect();
    match found[..] {
        [i] => Ok(i),
        [] => Err(Error::invalid(path, format!("<{}> has no <{name}>", els[parent].name))),
        _ => Err(Error::unsupported(
            path,
            format!("{} <{name}> elements in <{}> (one is read)", found.len(), els[parent].name),
        )),
    }
}

/// Dims and geometry from `<ImageData>` and its one `<Piece>`.
struct Image {
    piece: usize,
    dims: [usize; 3],
    voxels: usize,
    geometry: Geometry,
    oriented: bool,
    flipped: bool,
}

impl Image {
    fn of(path: &Path, els: &[Element], root: usize) -> Result<Image, Error> {
        let image = only_child(path, els, root, "ImageData")?;
        let pieces: Vec<usize> = children(els, image, "Piece").collect();
        let piece = match pieces[..] {
            [p] => p,
            [] => return Err(Error::invalid(path, "<ImageData> has no <Piece>")),
            _ => {
                return Err(Error::unsupported(
                    path,
                    format!("{} pieces (one piece is read; save the image as one piece)", pieces.len()),
                ))
            }
        };
        let im = &els[image];
        let whole: Vec<i64> = numbers(path, im, "WholeExtent", 6)?.ok_or_else(|| Error::invalid(path, "ImageData has no WholeExtent"))?;
        if let Some(e) = numbers::<i64>(path, &els[piece], "Extent", 6)? {
            if e != whole {
                return Err(Error::unsupported(
                    path,
                    format!("Piece Extent {e:?} is not the WholeExtent {whole:?} (a piece of a larger image)"),
                ));
            }
        }
        let mut dims = [0usize; 3];
        for a in 0..3 {
            let (lo, hi) = (whole[2 * a], whole[2 * a + 1]);
            dims[a] = hi
                .checked_sub(lo)
                .and_then(|d| d.checked_add(1))
                .filter(|&d| d >= 1)
                .and_then(|d| usize::try_from(d).ok())
                .ok_or_else(|| Error::invalid(path, format!("WholeExtent {whole:?}: axis {a} ends before it starts")))?;
        }
        let voxels = check_dims(dims).map_err(|e| Error::new(path, ErrorKind::Volume(e)))?;
        let spacing: [f64; 3] = numbers(path, im, "Spacing", 3)?.map_or([1.0; 3], |v| [v[0], v[1], v[2]]);
        let origin: [f64; 3] = numbers(path, im, "Origin", 3)?.map_or([0.0; 3], |v| [v[0], v[1], v[2]]);
        let rows: Option<Vec<f64>> = numbers(path, im, "Direction", 9)?;
        let oriented = rows.is_some();
        let d = rows.map_or(Mat3::IDENTITY, |r| Mat3 {
            m: [[r[0], r[1], r[2]], [r[3], r[4], r[5]], [r[6], r[7], r[8]]],
        });
        // Extent index (lo, …) is voxel 0: the origin moves there.
        let start = Vec3::new(
            spacing[0] * whole[0] as f64,
            spacing[1] * whole[2] as f64,
            spacing[2] * whole[4] as f64,
        );
        let o = Vec3::from_array(origin) + d * start;
        // A negative spacing is a flipped axis.
        let flip = spacing.map(|s| if s < 0.0 { -1.0 } else { 1.0 });
        let geometry = Geometry {
            spacing: spacing.map(f64::abs),
            origin: o.to_array(),
            direction: d * Mat3::diag(flip),
        };
        geometry.validate().map_err(|e| Error::new(path, ErrorKind::Volume(e)))?;
        Ok(Image {
            piece,
            dims,
            voxels,
            geometry,
            oriented,
            flipped: flip.contains(&-1.0),
        })
    }
}

/// Exactly `n` numbers of attribute `key`, or None when it is absent.
fn numbers<T: std::str::FromStr>(path: &Path, e: &Element, key: &str, n: usize) -> Result<Option<Vec<T>>, Error> {
    let Some(v) = e.attr(key) else { return Ok(None) };
    let parsed: Option<Vec<T>> = v.split_whitespace().map(|x| x.parse().ok()).collect();
    match parsed {
        Some(p) if p.len() == n => Ok(Some(p)),
        _ => Err(Error::invalid(path, format!("{} {key}=\"{v}\" is not {n} numbers", e.name))),
    }
}

/// The scalar array read: which element, its name and type.
struct Array {
    index: usize,
    name: String,
    dtype: DType,
    type_name: String,
}

impl Array {
    /// `PointData`'s active scalars (`Scalars=`), else its first
    /// one-component array.
    fn pick(path: &Path, els: &[Element], piece: usize) -> Result<Array, Error> {
        let point_data = children(els, piece, "PointData").next();
        let arrays: Vec<usize> = point_data.map(|p| children(els, p, "DataArray").collect()).unwrap_or_default();
        let name_of = |i: usize| els[i].attr("Name").unwrap_or("").to_string();
        let components = |i: usize| els[i].attr("NumberOfComponents").unwrap_or("1").trim().to_string();
        let active = point_data.and_then(|p| els[p].attr("Scalars")).filter(|s| !s.is_empty());
        let index = match active {
            Some(s) => *arrays
                .iter()
                .find(|&&i| name_of(i) == s)
                .ok_or_else(|| Error::invalid(path, format!("PointData Scalars=\"{s}\" names no DataArray")))?,
            None => match arrays.iter().find(|&&i| components(i) == "1") {
                Some(&i) => i,
                None if !arrays.is_empty() => {
                    let names: Vec<String> = arrays
                        .iter()
                        .map(|&i| format!("'{}' ({} components)", name_of(i), components(i)))
                        .collect();
                    return Err(Error::unsupported(
                        path,
                        format!(
                            "PointData holds only multi-component arrays: {} (brickcast reads scalar volumes)",
                            names.join(", ")
                        ),
                    ));
                }
                None => {
                    let cells = children(els, piece, "CellData").any(|c| children(els, c, "DataArray").next().is_some());
                    return Err(if cells {
                        Error::unsupported(path, "the data are CellData (a value per cell); brickcast reads PointData")
                    } else {
                        Error::invalid(path, "the Piece has no PointData array")
                    });
                }
            },
        };
        let name = name_of(index);
        if components(index) != "1" {
            return Err(Error::unsupported(
                path,
                format!(
                    "array '{name}' has {} components (brickcast reads scalar volumes)",
                    components(index)
                ),
            ));
        }
        let type_name = els[index].attr("type").unwrap_or("").to_string();
        let known = DType::ALL.into_iter().find(|&d| vtk_name(d) == type_name);
        let dtype = match (known, type_name.as_str()) {
            (Some(d), _) => d,
            (None, "Char") => DType::I8,
            (None, "Int64" | "UInt64") => {
                return Err(Error::unsupported(
                    path,
                    format!("array '{name}' of type {type_name} (64-bit integers)"),
                ))
            }
            (None, "") => return Err(Error::invalid(path, format!("array '{name}' has no type"))),
            (None, t) => return Err(Error::unsupported(path, format!("array '{name}' of type {t}"))),
        };
        Ok(Array {
            index,
            name,
            dtype,
            type_name,
        })
    }
}

/// VTK's name of an element type (`type=` of a DataArray).
fn vtk_name(d: DType) -> &'static str {
    match d {
        DType::U8 => "UInt8",
        DType::I8 => "Int8",
        DType::U16 => "UInt16",
        DType::I16 => "Int16",
        DType::U32 => "UInt32",
        DType::I32 => "Int32",
        DType::F32 => "Float32",
        DType::F64 => "Float64",
    }
}

/// Where the chosen array's bytes come from.
enum Source<'a> {
    /// ASCII numbers, decoded to little-endian bytes.
    Ascii(Vec<u8>),
    /// Base64 text inside the XML.
    Inline { text: &'a str, framing: Framing },
    /// In the file from byte `start` on, raw or base64.
    Appended {
        start: u64,
        encoding: Encoding,
        framing: Framing,
        file_len: u64,
    },
}

impl<'a> Source<'a> {
    fn of(path: &Path, head: &'a Head, file: &FileInfo, array: &Array, el: &Element, expected: u64) -> Result<Source<'a>, Error> {
        let framing = Framing {
            word: file.word,
            endian: file.endian,
            zlib: file.zlib,
        };
        let text = &head.text[el.text.clone()];
        match el.attr("format").unwrap_or("") {
            "ascii" => {
                let bytes = decode_ascii(text.as_bytes(), array.dtype, expected).map_err(|e| match e {
                    TextError::Truncated(m) => Error::truncated(path, format!("array '{}': {m}", array.name)),
                    TextError::Invalid(m) => Error::invalid(path, format!("array '{}': {m}", array.name)),
                })?;
                Ok(Source::Ascii(bytes))
            }
            "binary" => Ok(Source::Inline { text, framing }),
            "appended" => {
                let a = head.appended.ok_or_else(|| {
                    Error::invalid(
                        path,
                        format!("array '{}' is appended, but the file has no <AppendedData>", array.name),
                    )
                })?;
                let offset: u64 = el
                    .attr("offset")
                    .and_then(|o| o.trim().parse().ok())
                    .ok_or_else(|| Error::invalid(path, format!("appended array '{}' has no valid offset", array.name)))?;
                let start = a.start.checked_add(offset).filter(|&s| s <= head.file_len).ok_or_else(|| {
                    Error::truncated(
                        path,
                        format!("array '{}' starts at offset {offset}, past the end of the file", array.name),
                    )
                })?;
                Ok(Source::Appended {
                    start,
                    encoding: a.encoding,
                    framing,
                    file_len: head.file_len,
                })
            }
            f => Err(Error::invalid(
                path,
                format!("array '{}' has format=\"{f}\" (ascii, binary or appended)", array.name),
            )),
        }
    }

    fn is_ascii(&self) -> bool {
        matches!(self, Source::Ascii(_))
    }

    /// Opens the array's binary stream; returns it and a bound on its bytes.
    fn open(&self, path: &Path) -> Result<(Box<dyn Read + 'a>, Framing, u64), Error> {
        match *self {
            Source::Ascii(_) => unreachable!("ASCII arrays have no binary stream"),
            Source::Inline { text, framing } => Ok((Box::new(Base64::new(text.as_bytes())), framing, base64_bound(text.len() as u64))),
            Source::Appended {
                start,
                encoding,
                framing,
                file_len,
            } => {
                let mut f = File::open(path).map_err(|e| Error::io(path, e))?;
                f.seek(SeekFrom::Start(start)).map_err(|e| Error::io(path, e))?;
                let left = file_len - start;
                Ok(match encoding {
                    Encoding::Raw => (Box::new(BufReader::with_capacity(1 << 16, f)), framing, left),
                    Encoding::Base64 => (Box::new(Base64::new(f)), framing, base64_bound(left)),
                })
            }
        }
    }

    /// Samples to allocate up front: all of them when the bytes are there
    /// uncompressed, else what the compressed bytes can inflate to.
    fn reserve(&self, path: &Path, expected: u64, dtype: DType, voxels: usize) -> Result<usize, Error> {
        if self.is_ascii() {
            return Ok(voxels);
        }
        let (mut r, framing, avail) = self.open(path)?;
        let body = read_header(&mut r, framing, expected, avail).map_err(|e| data_error(path, e))?;
        Ok(match body {
            Body::Plain => voxels,
            Body::Blocks { .. } => (inflate_bound(body.stored(expected)) / dtype.size() as u64).min(voxels as u64) as usize,
        })
    }

    /// One pass over the array's bytes.
    fn stream(&self, path: &Path, expected: u64, sink: &mut Sink<'_>) -> Result<(), Error> {
        if let Source::Ascii(bytes) = self {
            feed(bytes, sink);
            return Ok(());
        }
        let (mut r, framing, avail) = self.open(path)?;
        let body = read_header(&mut r, framing, expected, avail).map_err(|e| data_error(path, e))?;
        stream_body(&mut r, &body, expected, sink).map_err(|e| data_error(path, e))
    }
}

fn data_error(path: &Path, e: DataError) -> Error {
    match e {
        DataError::Truncated(m) => Error::truncated(path, m),
        DataError::Invalid(m) => Error::invalid(path, m),
    }
}

#[cfg(test)]
mod tests;
