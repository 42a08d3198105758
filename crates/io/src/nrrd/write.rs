//! NRRD out: an attached, gzip-encoded NRRD0004 in LPS, written atomically
//! (`brickcast convert`). [`super::load`] reads every file written here back
//! to the same data values and geometry.

use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

use brickcast_core::{ValueMapping, Volume};
use flate2::write::GzEncoder;
use flate2::Compression;

use super::header::{KEY_OFFSET, KEY_SCALE};
use crate::atomic::write_atomic;
use crate::error::Error;

/// Writes `volume` as an attached, gzip-encoded NRRD0004 in LPS, atomically.
///
/// Element type: `short` holding the data values when the mapping is
/// integral with scale 1 and the values fit in i16 (CT in HU: Slicer, ITK
/// and teem read the HU directly); otherwise `ushort` holding the stored
/// values, with any non-identity mapping recorded as the key/value pairs
/// `brickcast_value_scale:=` and `brickcast_value_offset:=` (other readers
/// see the stored values). [`super::load`] reads either back to the same data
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

#[cfg(test)]
mod tests {
    use brickcast_core::Geometry;

    use super::*;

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
