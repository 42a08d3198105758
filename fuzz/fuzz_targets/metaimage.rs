//! MetaImage (`brickcast_io::metaimage` through `brickcast_io::load`).
//!
//! Input: byte 0 picks how the rest becomes files (mod 3):
//! 0. `in.mha`, as given;
//! 1. `in.mha` with everything after the `ElementDataFile` line zlib-compressed
//!    by the harness (for headers saying `CompressedData = True`);
//! 2. a detached header `in.mhd` (up to its `ElementDataFile` line); what
//!    follows is written as `in.raw` and, compressed, as `in.zraw` (the
//!    seeds' `ElementDataFile` names one of them).
#![no_main]

use brickcast_fuzz as h;
use libfuzzer_sys::fuzz_target;

/// (header up to and including the `ElementDataFile` line, the rest).
fn split_header(file: &[u8]) -> (&[u8], &[u8]) {
    let (before, rest) = h::split_after(file, b"ElementDataFile");
    let (line, _) = h::split_after(rest, b"\n");
    file.split_at(before.len() + line.len())
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, file)) = data.split_first() else { return };
    let dir = h::fresh_dir("metaimage");
    let path = match mode % 3 {
        0 => h::write(&dir, "in.mha", file),
        1 => {
            let (header, payload) = split_header(file);
            h::write(&dir, "in.mha", &[header, &h::zlib(payload)].concat())
        }
        _ => {
            let (header, payload) = split_header(file);
            h::write(&dir, "in.raw", payload);
            h::write(&dir, "in.zraw", &h::zlib(payload));
            h::write(&dir, "in.mhd", header)
        }
    };
    h::load_and_check(&path);
});
