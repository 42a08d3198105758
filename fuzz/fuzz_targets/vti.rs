//! VTK XML ImageData (`brickcast_io::vti` through `brickcast_io::load`):
//! the XML tokenizer, attribute checks, ascii / base64 / appended raw data,
//! VTK's binary framing and zlib blocks.
//!
//! Input: the file `in.vti`, as given (no mode byte).
#![no_main]

use brickcast_fuzz as h;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = h::fresh_dir("vti");
    let path = h::write(&dir, "in.vti", data);
    h::load_and_check(&path);
});
