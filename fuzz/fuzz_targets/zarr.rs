//! OME-Zarr stores (`brickcast_io::zarr` through `brickcast_io::load`): the
//! NGFF `multiscales` JSON (axes, datasets, transformations, units),
//! brickcast's attributes, zarrs' array metadata (Zarr v2 and v3), codecs,
//! chunk decoding, and the level choice.
//!
//! Input: byte 0 holds flags, the rest is up to three files separated by
//! [`SEPARATOR`]: the group's metadata, array `0`'s metadata and its first
//! chunk, written into `s.ome.zarr/`. Bit 0 clear: Zarr v3 (`zarr.json`,
//! `0/zarr.json`, `0/c/0/0/0`); set: Zarr v2 (`.zattrs` with a fixed
//! `.zgroup`, `0/.zarray`, `0/0.0.0`). Bits 1–2 pick the load: level 0 (the
//! default choice), `--level 1`, a 1 KiB memory budget, or a 1 GiB one.
#![no_main]

use brickcast_fuzz as h;
use brickcast_io::LoadOptions;
use libfuzzer_sys::fuzz_target;

/// Between the files of one input (also in `fuzz/dict/zarr.dict`).
const SEPARATOR: &[u8] = b"--brickcast-file--";

fuzz_target!(|data: &[u8]| {
    let Some((&flags, mut rest)) = data.split_first() else { return };
    let dir = h::fresh_dir("zarr");
    let store = dir.join("s.ome.zarr");
    std::fs::create_dir_all(store.join("0/c/0/0")).expect("create the store folders");
    let v2 = flags & 1 == 1;
    let names: [&str; 3] = match v2 {
        false => ["zarr.json", "0/zarr.json", "0/c/0/0/0"],
        true => [".zattrs", "0/.zarray", "0/0.0.0"],
    };
    if v2 {
        h::write(&store, ".zgroup", br#"{"zarr_format": 2}"#);
    }
    for (k, name) in names.iter().enumerate() {
        let (file, tail) = match rest.windows(SEPARATOR.len()).position(|w| w == SEPARATOR) {
            Some(i) if k < 2 => (&rest[..i], &rest[i + SEPARATOR.len()..]),
            _ => (rest, &[][..]),
        };
        h::write(&store, name, file);
        rest = tail;
        if rest.is_empty() {
            break;
        }
    }
    let opts = match flags >> 1 & 3 {
        0 => LoadOptions::default(),
        1 => LoadOptions { level: Some(1), ..LoadOptions::default() },
        2 => LoadOptions { memory_budget: Some(1 << 10), ..LoadOptions::default() },
        _ => LoadOptions { memory_budget: Some(1 << 30), ..LoadOptions::default() },
    };
    h::check(brickcast_io::load(&store, &opts));
});
