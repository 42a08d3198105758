//! NIfTI-1 header (348 bytes), read by the `nifti` crate, and the header
//! both versions become: [`Header`], the fields `nifti::load` uses, in
//! plain numbers. NIfTI-2 (`v2`) widens the same fields, so it fills the
//! same struct; everything after the header is shared.

use std::path::Path;

use nifti::{Endianness, NiftiHeader};

use crate::error::Error;
use crate::sample::Endian;

/// Size of a NIfTI-1 header, and its `sizeof_hdr`.
pub(crate) const HEADER_LEN: usize = 348;

/// A NIfTI-1 or NIfTI-2 header in plain numbers: the fields [`load`](super::load) uses.
#[derive(Clone, Debug)]
pub(crate) struct Header {
    /// 1 or 2.
    pub version: u8,
    /// Single file (`n+1`/`n+2`) rather than a `.hdr`/`.img` pair.
    pub single: bool,
    pub dim: [i64; 8],
    pub datatype: i16,
    pub bitpix: i16,
    pub endian: Endian,
    /// Where the voxels start in the image file, or why `vox_offset` is unusable.
    pub offset: Result<u64, String>,
    pub pixdim: [f64; 8],
    pub scl_slope: f64,
    pub scl_inter: f64,
    pub descrip: Vec<u8>,
    pub qform_code: i32,
    pub sform_code: i32,
    /// quatern_b, c, d.
    pub quatern: [f64; 3],
    /// qoffset_x, y, z.
    pub qoffset: [f64; 3],
    /// srow_x, srow_y, srow_z.
    pub srow: [[f64; 4]; 3],
}

impl Header {
    pub(crate) fn from_nifti1(h: &NiftiHeader) -> Header {
        let single = &h.magic == b"n+1\0";
        let o = h.vox_offset;
        let offset = if single {
            if !o.is_finite() || o < 348.0 || o.fract() != 0.0 {
                Err(format!("vox_offset {o} (must be an integer ≥ 348)"))
            } else {
                Ok(o as u64)
            }
        } else if o.is_finite() && o >= 0.0 && o.fract() == 0.0 {
            // In a pair the .img holds only voxels; vox_offset may skip a prefix.
            Ok(o as u64)
        } else {
            Ok(0)
        };
        Header {
            version: 1,
            single,
            dim: h.dim.map(i64::from),
            datatype: h.datatype,
            bitpix: h.bitpix,
            endian: match h.endianness {
                Endianness::Little => Endian::Little,
                Endianness::Big => Endian::Big,
            },
            offset,
            pixdim: h.pixdim.map(f64::from),
            scl_slope: h.scl_slope as f64,
            scl_inter: h.scl_inter as f64,
            descrip: h.descrip.clone(),
            qform_code: h.qform_code.into(),
            sform_code: h.sform_code.into(),
            quatern: [h.quatern_b, h.quatern_c, h.quatern_d].map(f64::from),
            qoffset: [h.quatern_x, h.quatern_y, h.quatern_z].map(f64::from),
            srow: [h.srow_x, h.srow_y, h.srow_z].map(|r| r.map(f64::from)),
        }
    }
}

/// Parses a NIfTI-1 header from `raw` (the first bytes of the file).
pub(crate) fn parse(path: &Path, raw: &[u8]) -> Result<Header, Error> {
    let n = raw.len();
    if n < HEADER_LEN {
        return Err(Error::truncated(path, format!("a NIfTI-1 header has 348 bytes, the file has {n}")));
    }
    if !matches!(&raw[344..HEADER_LEN], b"n+1\0" | b"ni1\0") {
        return Err(Error::unsupported(
            path,
            "no NIfTI-1 magic ('n+1' or 'ni1' at byte 344): plain ANALYZE 7.5 is not read",
        ));
    }
    NiftiHeader::from_reader(&raw[..HEADER_LEN])
        .map(|h| Header::from_nifti1(&h))
        .map_err(|e| Error::invalid(path, format!("NIfTI header: {e}")))
}
