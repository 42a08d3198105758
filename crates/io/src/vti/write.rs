//! `.vti` out (`brickcast convert … -o x.vti`): appended raw data,
//! zlib-compressed in 1 MiB blocks, `UInt64` headers, little-endian, with
//! `Origin`, `Spacing` and `Direction`; written atomically. VTK ≥ 9 and
//! PyVista read every file written here to the same values and geometry
//! (VTK 8 ignores `Direction`), and [`super::load`] to the same volume.
//!
//! Element type: the data values themselves, in the narrowest type that
//! holds every one exactly — the source's type when the caller names it and
//! it still holds them (`uint8` stays `UInt8`), else `Int16` for HU-like
//! data (signed 16-bit mapping or negative values) and `UInt16` for unsigned
//! ones, `Int32` beyond them. A volume whose mapping is not integral (floats
//! quantized to 16 bits) is written as `Float64` values `stored·scale +
//! offset`: VTK sees the real values; reading the file back gives the same
//! stored values when they span the 16-bit range, as the quantizer leaves
//! them (values equal up to the last bit of `f64` rounding).
//!
//! The compression header precedes the blocks, and a block's compressed size
//! is known only once it is compressed: the header is written as zeros,
//! the blocks after it (compressed in parallel, a few at a time, so memory
//! stays a few blocks), and the header filled in at the end.

use std::fmt::Write as _;
use std::io::{self, Seek, SeekFrom, Write};
use std::path::Path;

use brickcast_core::{ValueMapping, Volume};
use flate2::write::ZlibEncoder;
use flate2::Compression;
use rayon::prelude::*;

use crate::atomic::write_atomic;
use crate::error::Error;
use crate::sample::DType;

/// Uncompressed bytes per zlib block (VTK's own default is 32 KiB; larger
/// blocks compress a little better and make a shorter header).
const BLOCK_BYTES: usize = 1 << 20;
/// Blocks compressed at a time.
const BLOCKS_IN_FLIGHT: usize = 16;

/// Writes `volume` as `.vti` in the narrowest exact type (see the module doc).
pub fn write(path: &Path, volume: &Volume) -> Result<(), Error> {
    write_as(path, volume, None)
}

/// Writes `volume` as `.vti`, in `like` (the source's element type) when it
/// holds every value exactly.
pub fn write_as(path: &Path, volume: &Volume, like: Option<DType>) -> Result<(), Error> {
    let kind = Kind::for_volume(volume, like);
    let xml = header_xml(volume, kind);
    let data = volume.data();
    let elem = kind.dtype().size();
    let per_block = BLOCK_BYTES / elem;
    let nblocks = data.len().div_ceil(per_block);
    let total = (data.len() * elem) as u64;
    write_atomic(path, |w| {
        w.write_all(xml.as_bytes())?;
        let header_at = w.stream_position()?;
        let words = 3 + nblocks;
        w.write_all(&vec![0u8; 8 * words])?;
        let mut sizes = Vec::with_capacity(nblocks);
        for group in data.chunks(per_block * BLOCKS_IN_FLIGHT) {
            let blocks: Vec<io::Result<Vec<u8>>> = group.par_chunks(per_block).map(|c| compress(c, kind)).collect();
            for b in blocks {
                let b = b?;
                sizes.push(b.len() as u64);
                w.write_all(&b)?;
            }
        }
        w.write_all(b"\n  </AppendedData>\n</VTKFile>\n")?;
        let last = total - (nblocks.saturating_sub(1) * per_block * elem) as u64;
        let mut header = vec![
            nblocks as u64,
            (per_block * elem) as u64,
            if last == (per_block * elem) as u64 { 0 } else { last },
        ];
        header.extend(&sizes);
        w.seek(SeekFrom::Start(header_at))?;
        w.write_all(&header.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>())?;
        w.seek(SeekFrom::End(0))?;
        Ok(())
    })
}

/// The zlib stream of one block's samples.
fn compress(stored: &[u16], kind: Kind) -> io::Result<Vec<u8>> {
    let mut bytes = Vec::with_capacity(stored.len() * kind.dtype().size());
    kind.encode(stored, &mut bytes);
    let mut z = ZlibEncoder::new(Vec::with_capacity(bytes.len() / 2), Compression::fast());
    z.write_all(&bytes)?;
    z.finish()
}

/// How stored values become the written data values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Kind {
    /// `value = stored + offset`, written as `dtype` (an integer type, or a
    /// float type that holds the integers exactly).
    Integral { dtype: DType, offset: i64 },
    /// `value = stored · scale + offset`, written as Float64.
    Real(ValueMapping),
}

impl Kind {
    pub(crate) fn for_volume(v: &Volume, like: Option<DType>) -> Kind {
        let m = v.mapping();
        let integral = m.scale == 1.0 && m.offset.fract() == 0.0 && m.offset.abs() < (1u64 << 52) as f64;
        if !integral {
            return Kind::Real(m);
        }
        let (lo, hi) = v.value_range();
        let fits = |d: DType| {
            let (min, max) = match d {
                DType::U8 => (0.0, 255.0),
                DType::I8 => (-128.0, 127.0),
                DType::U16 => (0.0, 65535.0),
                DType::I16 => (-32768.0, 32767.0),
                DType::U32 => (0.0, u32::MAX as f64),
                DType::I32 => (i32::MIN as f64, i32::MAX as f64),
                DType::F32 => (-16777216.0, 16777216.0),
                DType::F64 => (-9007199254740992.0, 9007199254740992.0),
            };
            lo >= min && hi <= max
        };
        let signed = m == ValueMapping::SIGNED16 || lo < 0.0;
        let first = if signed { DType::I16 } else { DType::U16 };
        let dtype = like
            .into_iter()
            .chain([first, DType::I32, DType::F64])
            .find(|&d| fits(d))
            .unwrap_or(DType::F64);
        Kind::Integral {
            dtype,
            offset: m.offset as i64,
        }
    }

    pub(crate) fn dtype(self) -> DType {
        match self {
            Kind::Integral { dtype, .. } => dtype,
            Kind::Real(_) => DType::F64,
        }
    }

    /// Appends the little-endian data values of `stored`. In range by
    /// construction ([`Kind::for_volume`] checked the value range).
    pub(crate) fn encode(self, stored: &[u16], out: &mut Vec<u8>) {
        match self {
            Kind::Real(m) => stored.iter().for_each(|&s| out.extend(m.to_value(s as f64).to_le_bytes())),
            Kind::Integral { dtype, offset } => {
                let v = |s: u16| s as i64 + offset;
                match dtype {
                    DType::U8 => out.extend(stored.iter().map(|&s| v(s) as u8)),
                    DType::I8 => out.extend(stored.iter().map(|&s| v(s) as i8 as u8)),
                    DType::U16 => stored.iter().for_each(|&s| out.extend((v(s) as u16).to_le_bytes())),
                    DType::I16 => stored.iter().for_each(|&s| out.extend((v(s) as i16).to_le_bytes())),
                    DType::U32 => stored.iter().for_each(|&s| out.extend((v(s) as u32).to_le_bytes())),
                    DType::I32 => stored.iter().for_each(|&s| out.extend((v(s) as i32).to_le_bytes())),
                    DType::F32 => stored.iter().for_each(|&s| out.extend((v(s) as f32).to_le_bytes())),
                    DType::F64 => stored.iter().for_each(|&s| out.extend((v(s) as f64).to_le_bytes())),
                }
            }
        }
    }
}

/// The XML up to and including the `_` that starts the appended data.
fn header_xml(volume: &Volume, kind: Kind) -> String {
    let g = volume.geometry();
    let d = volume.dims();
    let extent = format!("0 {} 0 {} 0 {}", d[0] - 1, d[1] - 1, d[2] - 1);
    let join = |v: &[f64]| v.iter().map(|x| format!("{x}")).collect::<Vec<_>>().join(" ");
    let direction: Vec<f64> = g.direction.m.iter().flatten().copied().collect();
    let (lo, hi) = volume.value_range();
    let mut s = String::new();
    // `write!` to a String cannot fail.
    let _ = writeln!(s, "<?xml version=\"1.0\"?>");
    let _ = writeln!(
        s,
        "<!-- written by brickcast {}; coordinates: LPS mm -->",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(
        s,
        "<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\" compressor=\"vtkZLibDataCompressor\">"
    );
    let _ = writeln!(
        s,
        "  <ImageData WholeExtent=\"{extent}\" Origin=\"{}\" Spacing=\"{}\" Direction=\"{}\">",
        join(&g.origin),
        join(&g.spacing),
        join(&direction)
    );
    let _ = writeln!(s, "    <Piece Extent=\"{extent}\">");
    let _ = writeln!(s, "      <PointData Scalars=\"values\">");
    let _ = writeln!(
        s,
        "        <DataArray type=\"{}\" Name=\"values\" format=\"appended\" RangeMin=\"{lo}\" RangeMax=\"{hi}\" offset=\"0\"/>",
        super::vtk_name(kind.dtype())
    );
    let _ = writeln!(s, "      </PointData>");
    let _ = writeln!(s, "      <CellData>\n      </CellData>");
    let _ = writeln!(s, "    </Piece>");
    let _ = writeln!(s, "  </ImageData>");
    let _ = write!(s, "  <AppendedData encoding=\"raw\">\n   _");
    s
}
