//! NIfTI-1 and NIfTI-2 (`brickcast_io::nifti` through `brickcast_io::load`).
//!
//! Input: byte 0 picks how the rest becomes files (mod 4):
//! 0. `in.nii`, as given;
//! 1. `in.nii.gz`, as given (mutated gzip streams);
//! 2. `in.nii.gz`, gzipped by the harness (mutated headers and voxels reach
//!    the gzip path as valid streams);
//! 3. a pair: the header (540 bytes when `sizeof_hdr` says NIfTI-2, in either
//!    byte order, else 348) as `in.hdr`, the rest as `in.img`.
#![no_main]

use brickcast_fuzz as h;
use libfuzzer_sys::fuzz_target;

/// Size of a NIfTI-1 header, and of a NIfTI-2 one.
const HEADER: usize = 348;
const HEADER2: usize = 540;

fuzz_target!(|data: &[u8]| {
    let Some((&mode, file)) = data.split_first() else { return };
    let dir = h::fresh_dir("nifti");
    let path = match mode % 4 {
        0 => h::write(&dir, "in.nii", file),
        1 => h::write(&dir, "in.nii.gz", file),
        2 => h::write(&dir, "in.nii.gz", &h::gzip(file)),
        _ => {
            let nifti2 = file
                .first_chunk::<4>()
                .is_some_and(|b| [i32::from_le_bytes(*b), i32::from_be_bytes(*b)].contains(&(HEADER2 as i32)));
            let (header, image) = file.split_at(file.len().min(if nifti2 { HEADER2 } else { HEADER }));
            h::write(&dir, "in.img", image);
            h::write(&dir, "in.hdr", header)
        }
    };
    h::load_and_check(&path);
});
