//! NRRD header: the `field: value` lines, then every field checked on its
//! own and against the others ([`Header::parse`]), then the three spatial
//! axes and the LPS geometry ([`Header::plan`]). Nothing here is sized by
//! the header before [`check_dims`] has passed.

use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

use brickcast_core::math::{Mat3, Vec3};
use brickcast_core::volume::check_dims;
use brickcast_core::{Geometry, ValueMapping};

use crate::error::{Error, ErrorKind};
use crate::sample::{DType, Endian};

/// Longest header we read: real headers are under 4 KiB; this bounds the
/// work on a file that is not NRRD at all.
const MAX_HEADER_BYTES: u64 = 1 << 20;
/// Key/value pairs the writer uses to record a non-trivial value mapping
/// on `ushort` data, so brickcast reads back exactly what it wrote.
pub(super) const KEY_SCALE: &str = "brickcast_value_scale";
pub(super) const KEY_OFFSET: &str = "brickcast_value_offset";

/// The header as read: field lines, key/value pairs, and where attached data
/// starts.
pub(super) struct RawHeader {
    /// `(normalized name, value, 1-based line number)`.
    pub(super) fields: Vec<(String, String, usize)>,
    pub(super) keyvals: Vec<(String, String)>,
    /// Byte after the blank line ending the header; None when the file ended
    /// first (a detached header without a blank line).
    pub(super) data_offset: Option<u64>,
}

pub(super) fn read_header(path: &Path) -> Result<RawHeader, Error> {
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

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Encoding {
    Raw,
    Gzip,
    Ascii,
    Hex,
}

/// Patient-space conventions we convert to LPS.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Space {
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
pub(super) struct Header {
    pub(super) dtype: DType,
    pub(super) sizes: Vec<usize>,
    pub(super) endian: Option<Endian>,
    pub(super) encoding: Encoding,
    pub(super) space: Option<Space>,
    pub(super) directions: Option<Vec<Option<[f64; 3]>>>,
    pub(super) origin: Option<[f64; 3]>,
    pub(super) spacings: Option<Vec<f64>>,
    pub(super) kinds: Option<Vec<String>>,
    /// -1 means "the data are the last bytes of the file" (raw only).
    pub(super) byte_skip: i64,
    pub(super) line_skip: u64,
    pub(super) data_file: Option<String>,
    pub(super) content: Option<String>,
    pub(super) keyvals: Vec<(String, String)>,
    pub(super) notes: Vec<String>,
}

/// What the header says to build, after every cross-field check.
pub(super) struct Plan {
    pub(super) dims: [usize; 3],
    pub(super) voxels: usize,
    /// The frame picked from a 4-D file's non-spatial axis (`None`: 3-D,
    /// or that axis holds one sample).
    pub(super) frame: Option<Frame>,
    pub(super) geometry: Geometry,
    pub(super) notes: Vec<String>,
}

/// One frame of a 4-D file: the data are runs of `inner` samples, runs of
/// frame `0, 1, …, count - 1` in turn; the frame's are the runs `≡ pick`
/// (mod `count`). `inner` is the product of the sizes before the frame
/// axis: 1 for interleaved layers (axis 0), the voxel count for stacked
/// volumes (axis 3).
#[derive(Clone, Copy, Debug)]
pub(super) struct Frame {
    pub(super) inner: usize,
    pub(super) count: usize,
    pub(super) pick: usize,
}

impl Frame {
    /// A sink that passes on only this frame's bytes of every chunk it gets,
    /// for samples of `size` bytes.
    pub(super) fn filter<'a, 'b>(self, size: usize, sink: &'a mut crate::stream::Sink<'b>) -> impl FnMut(&[u8]) + use<'a, 'b> {
        let run = (self.inner * size) as u64;
        let mut pos = 0u64;
        let mut kept = Vec::new();
        move |mut bytes: &[u8]| {
            kept.clear();
            while !bytes.is_empty() {
                let (r, off) = (pos / run, pos % run);
                let n = ((run - off) as usize).min(bytes.len());
                if r % self.count as u64 == self.pick as u64 {
                    kept.extend_from_slice(&bytes[..n]);
                }
                pos += n as u64;
                bytes = &bytes[n..];
            }
            if !kept.is_empty() {
                sink(&kept);
            }
        }
    }
}

impl Header {
    /// Checks every field on its own and against the others, in the order
    /// of the steps below (so the first problem in that order is reported).
    pub(super) fn parse(path: &Path, raw: &RawHeader) -> Result<Header, Error> {
        let f = Fields { path, raw };
        let mut notes = Vec::new();
        let (dtype, sizes, encoding, endian) = f.layout()?;
        let dimension = sizes.len();
        let (space, directions, origin) = f.space(dimension, &mut notes)?;
        let (spacings, kinds) = f.per_axis(dimension)?;
        let (byte_skip, line_skip, data_file) = f.data_location(encoding)?;
        let content = f.extras(&mut notes)?;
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
    pub(super) fn plan(&self, path: &Path, frame: Option<usize>) -> Result<Plan, Error> {
        let mut notes = self.notes.clone();
        let spatial = self.spatial_axes(path, frame.is_some())?;
        let dims = [self.sizes[spatial[0]], self.sizes[spatial[1]], self.sizes[spatial[2]]];
        // Before anything is sized from the header.
        let voxels = check_dims(dims).map_err(|e| Error::new(path, ErrorKind::Volume(e)))?;
        let frame = self.pick_frame(path, frame, &mut notes)?;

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
            frame,
            geometry,
            notes,
        })
    }

    /// Frames of the non-spatial axis (1 for a 3-D file): the layers of a
    /// Slicer `.seg.nrrd`, the components or time points of other 4-D files.
    pub(super) fn frames(&self) -> usize {
        match self.extra_axis() {
            Some(a) if self.sizes.len() == 4 => self.sizes[a],
            _ => 1,
        }
    }

    /// The non-spatial axis of a 4-D file.
    fn extra_axis(&self) -> Option<usize> {
        self.is_spatial().iter().position(|&s| !s)
    }

    /// Which axes span space: those with a space direction, else those of
    /// a spatial kind, else all three of a 3-D file or the three beside a
    /// leading singleton (or else a trailing axis) of a 4-D one.
    fn is_spatial(&self) -> Vec<bool> {
        let dimension = self.sizes.len();
        let by_kind: Option<Vec<bool>> = self.kinds.as_ref().map(|k| k.iter().map(|k| !is_non_spatial_kind(k)).collect());
        match (&self.directions, by_kind) {
            (Some(dirs), _) => dirs.iter().map(Option::is_some).collect(),
            (None, Some(v)) if dimension == 3 || v.iter().filter(|&&s| s).count() == 3 => v,
            // 4-D without telling kinds: the extra axis is a leading or
            // trailing singleton.
            _ if dimension == 3 => vec![true; 3],
            _ if self.sizes[0] == 1 => vec![false, true, true, true],
            _ => vec![true, true, true, false],
        }
    }

    /// `--frame f` of a 4-D file: which samples of the data are the frame's.
    fn pick_frame(&self, path: &Path, frame: Option<usize>, notes: &mut Vec<String>) -> Result<Option<Frame>, Error> {
        let count = self.frames();
        let Some(f) = frame else { return Ok(None) };
        if f >= count {
            return Err(Error::invalid(
                path,
                if count == 1 {
                    format!("frame {f} requested, but the file holds a single volume (frame 0)")
                } else {
                    format!(
                        "frame {f} requested, but the file holds frames 0..{} (sizes {:?})",
                        count - 1,
                        self.sizes
                    )
                },
            ));
        }
        if count == 1 {
            return Ok(None);
        }
        let axis = self.extra_axis().expect("frames() > 1 found the axis");
        notes.push(format!("frame {f} of the {count} on axis {axis}"));
        Ok(Some(Frame {
            inner: self.sizes[..axis].iter().product(),
            count,
            pick: f,
        }))
    }

    /// The three axes that span space, in file order. With dimension 4 the
    /// remaining axis must hold a single sample (its layout then equals the
    /// 3-D one), unless a frame of it is asked for (`frame_asked`).
    fn spatial_axes(&self, path: &Path, frame_asked: bool) -> Result<[usize; 3], Error> {
        let dimension = self.sizes.len();
        let is_spatial = self.is_spatial();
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
            if self.sizes[a] != 1 && !frame_asked {
                let kind = self.kinds.as_ref().map(|k| format!(" (kind '{}')", k[a])).unwrap_or_default();
                return Err(Error::unsupported(
                    path,
                    format!(
                        "axis {a}{kind} holds {} samples per voxel: multi-component or 4-D data (sizes {:?}); pick one with --frame",
                        self.sizes[a], self.sizes
                    ),
                ));
            }
        }
        Ok([axes[0], axes[1], axes[2]])
    }

    /// The mapping brickcast's writer recorded on `ushort` data, if any.
    pub(super) fn brickcast_mapping(&self, notes: &mut Vec<String>) -> Option<ValueMapping> {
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

/// The field lines of a header, and errors that name the line and field.
struct Fields<'a> {
    path: &'a Path,
    raw: &'a RawHeader,
}

/// `space`, `space directions` (one optional vector per axis) and `space origin`.
type SpaceFields = (Option<Space>, Option<Vec<Option<[f64; 3]>>>, Option<[f64; 3]>);
/// `spacings` and `kinds`, one entry per axis.
type PerAxis = (Option<Vec<f64>>, Option<Vec<String>>);

impl Fields<'_> {
    /// A field's value and line number.
    fn get(&self, name: &str) -> Option<(&str, usize)> {
        self.raw.fields.iter().find(|(n, _, _)| n == name).map(|(_, v, l)| (v.as_str(), *l))
    }

    fn required(&self, name: &str) -> Result<(&str, usize), Error> {
        self.get(name)
            .ok_or_else(|| Error::invalid(self.path, format!("required field '{name}' is missing")))
    }

    fn inv(&self, line: usize, field: &str, msg: String) -> Error {
        Error::invalid(self.path, format!("line {line}: '{field}': {msg}"))
    }

    /// `type`, `dimension`, `sizes`, `encoding` and `endian`: what the samples are.
    fn layout(&self) -> Result<(DType, Vec<usize>, Encoding, Option<Endian>), Error> {
        let path = self.path;
        let (type_str, _) = self.required("type")?;
        let dtype = parse_type(path, type_str)?;

        let (dim_str, dim_line) = self.required("dimension")?;
        let dimension: usize = dim_str
            .parse()
            .map_err(|_| self.inv(dim_line, "dimension", format!("'{dim_str}' is not a whole number")))?;
        if dimension != 3 && dimension != 4 {
            return Err(Error::unsupported(
                path,
                format!("dimension {dimension} (brickcast reads 3-D volumes, or 4-D with one sample on the extra axis)"),
            ));
        }

        let (sizes_str, sizes_line) = self.required("sizes")?;
        let sizes = sizes_str
            .split_whitespace()
            .map(|t| t.parse::<usize>().ok().filter(|&s| s > 0).ok_or(t))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|t| self.inv(sizes_line, "sizes", format!("'{t}' is not a positive whole number")))?;
        if sizes.len() != dimension {
            return Err(self.inv(
                sizes_line,
                "sizes",
                format!("{} sizes given for dimension {dimension}", sizes.len()),
            ));
        }

        let (enc_str, _) = self.required("encoding")?;
        let encoding = parse_encoding(path, enc_str)?;

        let endian = match self.get("endian") {
            Some((e, line)) => Some(match e.to_ascii_lowercase().as_str() {
                "little" => Endian::Little,
                "big" => Endian::Big,
                _ => return Err(self.inv(line, "endian", format!("'{e}' is neither 'little' nor 'big'"))),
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
        Ok((dtype, sizes, encoding, endian))
    }

    /// `space` / `space dimension`, `space directions` and `space origin`.
    fn space(&self, dimension: usize, notes: &mut Vec<String>) -> Result<SpaceFields, Error> {
        let path = self.path;
        let space = match self.get("space") {
            Some((s, line)) => Some(parse_space(path, line, s)?),
            None => None,
        };
        let space_dim = match (self.get("spacedimension"), space) {
            (Some((s, line)), sp) => {
                let n: usize = s
                    .parse()
                    .map_err(|_| self.inv(line, "space dimension", format!("'{s}' is not a whole number")))?;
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

        let directions = match self.get("spacedirections") {
            Some((s, line)) => {
                if space_dim.is_none() {
                    return Err(self.inv(line, "space directions", "given without 'space' or 'space dimension'".into()));
                }
                let v = parse_vectors(s).map_err(|m| self.inv(line, "space directions", m))?;
                if v.len() != dimension {
                    return Err(self.inv(line, "space directions", format!("{} entries for dimension {dimension}", v.len())));
                }
                Some(v)
            }
            None => None,
        };
        let origin = match self.get("spaceorigin") {
            Some((s, line)) => {
                let v = parse_vectors(s).map_err(|m| self.inv(line, "space origin", m))?;
                match v.as_slice() {
                    [Some(o)] => Some(*o),
                    _ => return Err(self.inv(line, "space origin", format!("'{s}' is not one vector (x,y,z)"))),
                }
            }
            None => None,
        };
        Ok((space, directions, origin))
    }

    /// `spacings` and `kinds`: one entry per axis.
    fn per_axis(&self, dimension: usize) -> Result<PerAxis, Error> {
        let spacings = match self.get("spacings") {
            Some((s, line)) => {
                let v = s
                    .split_whitespace()
                    .map(|t| t.parse::<f64>().map_err(|_| t))
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|t| self.inv(line, "spacings", format!("'{t}' is not a number")))?;
                if v.len() != dimension {
                    return Err(self.inv(line, "spacings", format!("{} values for dimension {dimension}", v.len())));
                }
                Some(v)
            }
            None => None,
        };
        let kinds = match self.get("kinds") {
            Some((s, line)) => {
                let v: Vec<String> = s.split_whitespace().map(|k| k.to_ascii_lowercase()).collect();
                if v.len() != dimension {
                    return Err(self.inv(line, "kinds", format!("{} kinds for dimension {dimension}", v.len())));
                }
                Some(v)
            }
            None => None,
        };
        Ok((spacings, kinds))
    }

    /// `byte skip`, `line skip` and `data file`: where the samples are.
    fn data_location(&self, encoding: Encoding) -> Result<(i64, u64, Option<String>), Error> {
        let path = self.path;
        let byte_skip = match self.get("byteskip") {
            Some((s, line)) => {
                let b: i64 = s
                    .parse()
                    .ok()
                    .filter(|&b| b >= -1)
                    .ok_or_else(|| self.inv(line, "byte skip", format!("'{s}' is not a whole number ≥ -1")))?;
                if b == -1 && encoding != Encoding::Raw {
                    return Err(self.inv(line, "byte skip", "-1 is only allowed with encoding 'raw'".into()));
                }
                b
            }
            None => 0,
        };
        let line_skip = match self.get("lineskip") {
            Some((s, line)) => s
                .parse()
                .map_err(|_| self.inv(line, "line skip", format!("'{s}' is not a whole number ≥ 0")))?,
            None => 0,
        };
        let data_file = match self.get("datafile") {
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
                    return Err(self.inv(line, "data file", "empty file name".into()));
                }
                Some(s.to_string())
            }
            None => None,
        };
        Ok((byte_skip, line_skip, data_file))
    }

    /// `measurement frame` and `space units` (noted), `content`, and a note
    /// for every field this reader does not know.
    fn extras(&self, notes: &mut Vec<String>) -> Result<Option<String>, Error> {
        if let Some((s, line)) = self.get("measurementframe") {
            let v = parse_vectors(s).map_err(|m| self.inv(line, "measurement frame", m))?;
            if v.len() != 3 || v.iter().any(|c| c.is_none()) {
                return Err(self.inv(line, "measurement frame", format!("'{s}' is not three vectors")));
            }
            notes.push(format!(
                "measurement frame {s} recorded; it applies to vector and tensor values, not to this scalar volume"
            ));
        }
        if let Some((s, _)) = self.get("spaceunits") {
            let units: Vec<&str> = s.split_whitespace().map(|u| u.trim_matches('"')).collect();
            if units.iter().any(|u| *u != "mm" && *u != "millimeters" && *u != "millimetres") {
                notes.push(format!("space units {s} read as millimetres"));
            }
        }
        let content = self.get("content").map(|(s, _)| s.to_string()).filter(|s| !s.is_empty());
        for (name, _, line) in &self.raw.fields {
            if !KNOWN_FIELDS.contains(&name.as_str()) {
                notes.push(format!("line {line}: unknown field '{name}' ignored"));
            }
        }
        Ok(content)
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
}
