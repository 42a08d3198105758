//! Headerless raw volumes (`brickcast_io::raw` through `brickcast_io::load`
//! with `LoadOptions::raw`, as `--raw-dims`/`--raw-type` give them).
//!
//! Input: 16 bytes of options, then the file: dims as three little-endian
//! `u16`, dtype (byte 6, mod 8), big endian (byte 7, bit 0), header offset
//! (`u16`, bytes 8..10), spacing per axis as a signed byte exponent of two
//! (bytes 10..13; 0x80 gives NaN, to reach the spacing checks) and three
//! spare bytes.
#![no_main]

use brickcast_fuzz as h;
use brickcast_io::{DType, Endian, LoadOptions, RawOptions};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((opts, file)) = data.split_first_chunk::<16>() else {
        return;
    };
    let u16_at = |i: usize| u16::from_le_bytes([opts[i], opts[i + 1]]);
    let spacing = |b: u8| if b == 0x80 { f64::NAN } else { 2f64.powi(b as i8 as i32) };
    let raw = RawOptions {
        dims: [u16_at(0) as usize, u16_at(2) as usize, u16_at(4) as usize],
        dtype: DType::ALL[opts[6] as usize % 8],
        endian: if opts[7] & 1 == 1 { Endian::Big } else { Endian::Little },
        spacing: [spacing(opts[10]), spacing(opts[11]), spacing(opts[12])],
        header_offset: u16_at(8) as u64,
    };
    let dir = h::fresh_dir("raw");
    let path = h::write(&dir, "in.raw", file);
    h::check(brickcast_io::load(
        &path,
        &LoadOptions {
            raw: Some(raw),
            ..LoadOptions::default()
        },
    ));
});
