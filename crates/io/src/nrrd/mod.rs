//! NRRD (teem's "nearly raw raster data", versions NRRD0001–NRRD0005):
//! reader for scalar 3-D volumes, and an attached gzip writer.
//!
//! Hand-written: no maintained Rust crate reads NRRD. The header is a few
//! dozen `field: value` lines, so parsing it here costs less than a
//! dependency and keeps every check in our hands.
//!
//! Reads: attached (`.nrrd`) and detached (`.nhdr` + `data file`) headers;
//! every NRRD spelling of the eight element types in [`DType`](crate::DType); `raw`,
//! `gzip`/`gz` (also zlib-wrapped), `ascii`/`text`/`txt` and `hex`
//! encodings; `space` (LPS, RAS, LAS, scanner-xyz, 3D-right-handed),
//! `space directions`, `space origin`, `spacings`, `byte skip` (including
//! `-1`), `line skip`, `kinds`, `measurement frame` (recorded in the notes:
//! it applies to vector values, not scalars) and `content`. A 4-D file is
//! read when its one non-spatial axis has a single sample, or one frame of
//! it when asked ([`load_frame`], `--frame`: a layer of a Slicer
//! `.seg.nrrd`, where the layers interleave on axis 0).
//!
//! Refuses with [`ErrorKind::Unsupported`](crate::ErrorKind::Unsupported) naming the feature: bzip2 and
//! other encodings, 64-bit integers, `block`, `data file: LIST` and
//! multi-file patterns, 4-D spaces, and 4-D data with more than one sample on
//! the extra axis when no frame is picked.
//!
//! Invariants: every header field is checked before it sizes anything;
//! dims pass [`check_dims`](brickcast_core::volume::check_dims) before any allocation; raw data is checked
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
//!
//! Files: `header` (lines → checked fields → plan), `data` (the data file
//! and its encodings), `write` (the writer).

use std::fs::File;
use std::io::Read;
use std::path::Path;

use crate::error::Error;
use crate::loaded::{Loaded, SourceInfo};
use crate::sample::{data_bytes, Endian};
use crate::stream::{self, Sink, Values};
use data::DataSource;
use header::{read_header, Encoding, Header};

mod data;
mod header;
mod write;

pub use write::write;

/// Loads a NRRD file (`.nrrd`, or a detached `.nhdr` header).
pub fn load(path: &Path) -> Result<Loaded, Error> {
    load_frame(path, None)
}

/// What a NRRD header says besides the volume: its `key:=value` pairs and
/// how many frames its non-spatial axis holds (1 for a 3-D file).
#[derive(Clone, Debug)]
pub struct Meta {
    pub keyvals: Vec<(String, String)>,
    pub frames: usize,
}

/// Reads and checks only the header of the NRRD file at `path`.
pub fn meta(path: &Path) -> Result<Meta, Error> {
    let raw = read_header(path)?;
    let h = Header::parse(path, &raw)?;
    h.plan(path, Some(0))?;
    Ok(Meta {
        keyvals: h.keyvals.clone(),
        frames: h.frames(),
    })
}

/// Loads frame `frame` of a 4-D NRRD file (a layer of a Slicer
/// `.seg.nrrd`); `None` or 0 for a 3-D file. Other frames' samples are
/// decoded and dropped as they stream past.
pub fn load_frame(path: &Path, frame: Option<usize>) -> Result<Loaded, Error> {
    let raw = read_header(path)?;
    let h = Header::parse(path, &raw)?;
    let plan = h.plan(path, frame)?;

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

    // Every frame's samples are in the data: all are read.
    let samples = plan.voxels.checked_mul(plan.frame.map_or(1, |f| f.count));
    let samples = samples.ok_or_else(|| Error::invalid(path, format!("sizes {:?} overflow", h.sizes)))?;
    let expected = data_bytes(samples, h.dtype);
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
        let mut framed = |sink: &mut Sink<'_>| match plan.frame {
            Some(f) => pass(&mut f.filter(h.dtype.size(), sink)),
            None => pass(sink),
        };
        stream::decode(h.dtype, endian, plan.dims, plan.geometry, values, reserve, &mut framed).map_err(|e| e.at(path))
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
