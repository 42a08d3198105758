//! DICOM series assembly (`brickcast_io::dicom` through `brickcast_io::load`):
//! header pass, length guard, grouping, sorting and spacing checks, pixel
//! decoding (native and every codec this build has), modality LUT.
//!
//! Input: byte 0 holds flags, the rest is one to three files separated by
//! [`SEPARATOR`] (a third separator and what follows stay in the third file).
//! The files are written as `IM0`, `IM1`, `IM2` into an empty folder; bit 0 of
//! byte 0 set loads `IM0` (a single file: multi-frame, or one slice whose
//! series is found in its folder), clear loads the folder; bits 0 and 1 both
//! set load `IM0` as a label map (`--labels`: the DICOM SEG reader).
//!
//! dicom-rs and its codecs run behind brickcast-io's panic fence
//! (`dicom::shielded`); their panics are allowed to unwind to it (see
//! `brickcast_fuzz::fence_panics_in`). Panics anywhere else abort.
#![no_main]

use brickcast_fuzz as h;
use libfuzzer_sys::fuzz_target;

/// Between the files of one input (also in `fuzz/dict/dicom_series.dict`).
const SEPARATOR: &[u8] = b"--brickcast-slice--";

/// The parsers and codecs that brickcast-io fences.
const FENCED: &[&str] = &["/dicom-", "/jpeg-decoder-", "/jpeg2k-", "/openjp2-", "/charls-"];

fuzz_target!(
    init: h::fence_panics_in(FENCED),
    |data: &[u8]| {
        let Some((&flags, mut rest)) = data.split_first() else { return };
        let dir = h::fresh_dir("dicom");
        let mut first = None;
        for k in 0..3 {
            let (file, tail) = match rest.windows(SEPARATOR.len()).position(|w| w == SEPARATOR) {
                Some(i) if k < 2 => (&rest[..i], &rest[i + SEPARATOR.len()..]),
                _ => (rest, &[][..]),
            };
            let p = h::write(&dir, &format!("IM{k}"), file);
            first.get_or_insert(p);
            rest = tail;
            if rest.is_empty() {
                break;
            }
        }
        match first {
            Some(p) if flags & 3 == 3 => h::load_labels_and_check(&p),
            Some(p) if flags & 1 == 1 => h::load_and_check(&p),
            _ => h::load_and_check(&dir),
        }
    }
);
