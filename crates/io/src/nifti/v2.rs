//! NIfTI-2 header (540 bytes): parsed here by hand, since the `nifti` crate
//! reads only NIfTI-1. The fields are the NIfTI-1 ones widened (`int64`
//! dims and `vox_offset`, `double` everything else) and reordered; the
//! voxels, datatypes, scaling and geometry are then handled exactly as for
//! NIfTI-1, by [`crate::nifti::load`].
//!
//! Byte order: `sizeof_hdr` is 540 read little- or big-endian. Magic (8
//! bytes at offset 4): `"n+2\0\r\n\x1a\n"` for a single `.nii`, `"ni2\0\r\n\x1a\n"`
//! for a `.hdr`/`.img` pair.

use std::path::Path;

use super::v1::Header;
use crate::error::Error;
use crate::sample::Endian;

/// Size of a NIfTI-2 header, and its `sizeof_hdr`.
pub(crate) const HEADER_LEN: usize = 540;

/// Whether the first four bytes are a NIfTI-2 `sizeof_hdr` (540, either order).
pub(crate) fn sniff(first: &[u8]) -> Option<Endian> {
    let b: [u8; 4] = first.get(..4)?.try_into().ok()?;
    if i32::from_le_bytes(b) == HEADER_LEN as i32 {
        Some(Endian::Little)
    } else if i32::from_be_bytes(b) == HEADER_LEN as i32 {
        Some(Endian::Big)
    } else {
        None
    }
}

/// Parses a NIfTI-2 header from `raw` (the first bytes of the file, at most
/// 540 used), in byte order `endian` (from [`sniff`]).
pub(crate) fn parse(path: &Path, raw: &[u8], endian: Endian) -> Result<Header, Error> {
    if raw.len() < HEADER_LEN {
        return Err(Error::truncated(
            path,
            format!("a NIfTI-2 header has {HEADER_LEN} bytes, the file has {}", raw.len()),
        ));
    }
    let raw = &raw[..HEADER_LEN];
    let single = match &raw[4..12] {
        b"n+2\0\r\n\x1a\n" => true,
        b"ni2\0\r\n\x1a\n" => false,
        m => {
            return Err(Error::invalid(
                path,
                format!(
                "sizeof_hdr is 540 (NIfTI-2), but the magic at byte 4 is {:?}, not \"n+2\\0\\r\\n\\x1a\\n\" or \"ni2\\0\\r\\n\\x1a\\n\"",
                String::from_utf8_lossy(m)
            ),
            ))
        }
    };
    let le = endian == Endian::Little;
    let bytes = |at: usize, n: usize| &raw[at..at + n];
    let i16_at = |at: usize| {
        let b = bytes(at, 2).try_into().unwrap();
        if le {
            i16::from_le_bytes(b)
        } else {
            i16::from_be_bytes(b)
        }
    };
    let i32_at = |at: usize| {
        let b = bytes(at, 4).try_into().unwrap();
        if le {
            i32::from_le_bytes(b)
        } else {
            i32::from_be_bytes(b)
        }
    };
    let i64_at = |at: usize| {
        let b = bytes(at, 8).try_into().unwrap();
        if le {
            i64::from_le_bytes(b)
        } else {
            i64::from_be_bytes(b)
        }
    };
    let f64_at = |at: usize| {
        let b = bytes(at, 8).try_into().unwrap();
        if le {
            f64::from_le_bytes(b)
        } else {
            f64::from_be_bytes(b)
        }
    };
    let f64s = |at: usize| -> [f64; 4] { [0, 1, 2, 3].map(|i| f64_at(at + 8 * i)) };

    // In a pair the .img holds only voxels; vox_offset may skip a prefix
    // (as for NIfTI-1, a negative one is taken as 0).
    let vox_offset = i64_at(168);
    let offset = if single {
        u64::try_from(vox_offset)
            .ok()
            .filter(|&o| o >= HEADER_LEN as u64)
            .ok_or_else(|| format!("vox_offset {vox_offset} (must be ≥ {HEADER_LEN} in a NIfTI-2 .nii)"))
    } else {
        Ok(u64::try_from(vox_offset).unwrap_or(0))
    };
    Ok(Header {
        version: 2,
        single,
        dim: [0, 1, 2, 3, 4, 5, 6, 7].map(|i| i64_at(16 + 8 * i)),
        datatype: i16_at(12),
        bitpix: i16_at(14),
        endian,
        offset,
        pixdim: [0, 1, 2, 3, 4, 5, 6, 7].map(|i| f64_at(104 + 8 * i)),
        scl_slope: f64_at(176),
        scl_inter: f64_at(184),
        descrip: bytes(240, 80).to_vec(),
        qform_code: i32_at(344),
        sform_code: i32_at(348),
        quatern: [f64_at(352), f64_at(360), f64_at(368)],
        qoffset: [f64_at(376), f64_at(384), f64_at(392)],
        srow: [f64s(400), f64s(432), f64s(464)],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sniffs_both_byte_orders() {
        assert_eq!(sniff(&540i32.to_le_bytes()), Some(Endian::Little));
        assert_eq!(sniff(&540i32.to_be_bytes()), Some(Endian::Big));
        assert_eq!(sniff(&348i32.to_le_bytes()), None);
        assert_eq!(sniff(&[1, 2]), None);
    }

    #[test]
    fn big_endian_fields_parse() {
        let mut h = vec![0u8; HEADER_LEN];
        h[0..4].copy_from_slice(&540i32.to_be_bytes());
        h[4..12].copy_from_slice(b"n+2\0\r\n\x1a\n");
        h[12..14].copy_from_slice(&4i16.to_be_bytes());
        h[24..32].copy_from_slice(&(1i64 << 40).to_be_bytes());
        h[112..120].copy_from_slice(&0.5f64.to_be_bytes());
        h[168..176].copy_from_slice(&544i64.to_be_bytes());
        h[184..192].copy_from_slice(&(-1024f64).to_be_bytes());
        h[472..480].copy_from_slice(&7.25f64.to_be_bytes());
        let p = Path::new("x.nii");
        let hdr = parse(p, &h, Endian::Big).unwrap();
        assert!(hdr.single);
        assert_eq!((hdr.datatype, hdr.dim[1], hdr.pixdim[1]), (4, 1 << 40, 0.5));
        assert_eq!((hdr.offset.clone().unwrap(), hdr.scl_inter, hdr.srow[2][1]), (544, -1024.0, 7.25));
        assert!(parse(p, &h[..539], Endian::Big).unwrap_err().to_string().contains("540 bytes"));
        h[6] = b'1';
        assert!(parse(p, &h, Endian::Big).unwrap_err().to_string().contains("magic"));
    }
}
