//! NRRD (`brickcast_io::nrrd` through `brickcast_io::load`).
//!
//! Input: byte 0 picks how the rest becomes files (mod 3):
//! 0. the rest is `in.nrrd`, as given (any encoding, mutated gzip streams too);
//! 1. `in.nrrd` with everything after the header's blank line gzipped by the
//!    harness, so that mutated payloads reach the gzip path as valid streams;
//! 2. a detached header `in.nhdr` (up to its blank line); what follows it is
//!    written as `in.raw` and, gzipped, as `in.raw.gz` (the seeds' `data file`
//!    names one of them).
#![no_main]

use brickcast_fuzz as h;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&mode, file)) = data.split_first() else { return };
    let dir = h::fresh_dir("nrrd");
    let path = match mode % 3 {
        0 => h::write(&dir, "in.nrrd", file),
        1 => {
            let (header, payload) = h::split_after(file, b"\n\n");
            h::write(&dir, "in.nrrd", &[header, &h::gzip(payload)].concat())
        }
        _ => {
            let (header, payload) = h::split_after(file, b"\n\n");
            h::write(&dir, "in.raw", payload);
            h::write(&dir, "in.raw.gz", &h::gzip(payload));
            h::write(&dir, "in.nhdr", header)
        }
    };
    h::load_and_check(&path);
});
