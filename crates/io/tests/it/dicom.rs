//! DICOM loading on real data (LIDC-IDRI-0001, pydicom's test files) and on
//! hand-made bad series. Tests that need `data/` print a note and pass when
//! it is absent; `scripts/fetch-sample-data.sh` fills it (CI runs it first).
//!
//! Expected numbers come from pydicom 3.0.2 + numpy (`apply_modality_lut`):
//! `tests/pydicom_expected.py data/lidc-idri-0001` for the LIDC series and
//! `tests/pydicom_codecs.py data/pydicom-test-files` for the transfer-syntax
//! matrix (with pylibjpeg, pylibjpeg-openjpeg, pylibjpeg-libjpeg and pyjpegls
//! installed for the compressed files).

use std::fs;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use crate::support;

use brickcast_io::{dicom, ErrorKind, LoadOptions, Loaded};
use dicom_core::{DataElement, PrimitiveValue, VR};
use dicom_dictionary_std::tags;
use dicom_object::DefaultDicomObject;

fn data_dir() -> Option<PathBuf> {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data");
    if d.join("lidc-idri-0001").is_dir() && d.join("pydicom-test-files").is_dir() {
        Some(d)
    } else {
        eprintln!("note: data/ is absent, test skipped (run scripts/fetch-sample-data.sh)");
        None
    }
}

/// A fresh, empty scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("brickcast-dicom-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

fn load(p: &Path) -> Result<Loaded, brickcast_io::Error> {
    brickcast_io::load(p, &LoadOptions::default())
}

/// Sum of all data values (HU for CT), as an integer.
fn value_sum(l: &Loaded) -> i64 {
    let m = l.volume.mapping();
    l.volume.data().iter().map(|&s| m.to_value(s as f64) as i64).sum()
}

fn slice_sum(l: &Loaded, k: usize) -> i64 {
    let [w, h, _] = l.volume.dims();
    let mut s = 0i64;
    for j in 0..h {
        for i in 0..w {
            s += l.volume.value(i, j, k) as i64;
        }
    }
    s
}

fn set(obj: &mut DefaultDicomObject, tag: dicom_core::Tag, vr: VR, v: impl Into<PrimitiveValue>) {
    obj.put(DataElement::new(tag, vr, v.into()));
}

/// Writes `n` copies of `src` as a series in `dir`: slice `k` at `position(k)`,
/// axial orientation, fresh SOP instance UIDs, then `edit` for anything else.
fn write_series(
    src: &Path,
    dir: &Path,
    series_uid: &str,
    n: usize,
    position: impl Fn(usize) -> [f64; 3],
    edit: impl Fn(&mut DefaultDicomObject, usize),
) {
    let base = dicom_object::open_file(src).unwrap();
    for k in 0..n {
        let mut obj = base.clone();
        let p = position(k);
        set(
            &mut obj,
            tags::IMAGE_POSITION_PATIENT,
            VR::DS,
            format!("{}\\{}\\{}", p[0], p[1], p[2]),
        );
        set(&mut obj, tags::IMAGE_ORIENTATION_PATIENT, VR::DS, "1\\0\\0\\0\\1\\0");
        if obj.get(tags::PIXEL_SPACING).is_none() {
            set(&mut obj, tags::PIXEL_SPACING, VR::DS, "0.5\\0.5");
        }
        set(&mut obj, tags::SERIES_INSTANCE_UID, VR::UI, series_uid);
        let sop = format!("{series_uid}.{k}");
        set(&mut obj, tags::SOP_INSTANCE_UID, VR::UI, sop.as_str());
        obj.update_meta(|m| m.media_storage_sop_instance_uid = sop.clone());
        edit(&mut obj, k);
        obj.write_to_file(dir.join(format!("s{k:03}.dcm"))).unwrap();
    }
}

fn axial(dz: f64) -> impl Fn(usize) -> [f64; 3] {
    move |k| [-10.0, -20.0, k as f64 * dz]
}

// ---------------------------------------------------------------- LIDC-IDRI-0001

/// Voxels (i = column, j = row, k = slice sorted along the normal) and their
/// HU, from `pydicom_expected.py`.
const LIDC_VOXELS: [([usize; 3], f64); 9] = [
    ([0, 0, 0], -2048.0),
    ([256, 256, 66], 399.0),
    ([100, 300, 10], -124.0),
    ([511, 511, 132], -2048.0),
    ([256, 400, 100], -77.0),
    ([300, 150, 0], -105.0),
    ([256, 64, 66], -1002.0), // air in front of the chest
    ([224, 384, 66], 1062.0), // vertebra
    ([17, 333, 120], -118.0),
];

#[test]
fn lidc_series_matches_pydicom() {
    let Some(data) = data_dir() else { return };
    let t = std::time::Instant::now();
    let l = load(&data.join("lidc-idri-0001")).unwrap();
    eprintln!("LIDC loaded in {:.3} s", t.elapsed().as_secs_f64());
    let v = &l.volume;
    let g = v.geometry();
    assert_eq!(v.dims(), [512, 512, 133]);
    // PixelSpacing 0.703125\0.703125; slices 2.5 mm apart (SliceThickness 2.5).
    assert_eq!(g.spacing, [0.703125, 0.703125, 2.5]);
    // Origin = IPP of the first slice along the normal (file 1-133.dcm,
    // InstanceNumber 133: neither name nor InstanceNumber order is used).
    assert_eq!(g.origin, [-166.0, -171.699997, -340.0]);
    assert_eq!(g.direction, brickcast_core::math::Mat3::IDENTITY);
    let last = v.world_from_index([0.0, 0.0, 132.0]);
    assert!((last.z - -10.0).abs() < 1e-9 && (last.y - -171.699997).abs() < 1e-9);
    // HU exact: int16 stored + 32768, as Volume::from_i16.
    assert_eq!(v.mapping(), brickcast_core::ValueMapping::SIGNED16);
    assert_eq!(v.value_range(), (-2048.0, 3071.0));
    for ([i, j, k], hu) in LIDC_VOXELS {
        assert_eq!(v.value(i, j, k), hu, "HU at ({i}, {j}, {k})");
    }
    assert!(v.value(256, 64, 66) < -900.0, "air ≈ -1000 HU");
    assert!(v.value(224, 384, 66) > 300.0, "bone > 300 HU");
    // Every voxel: the sum of all HU and of the first slices, as pydicom+numpy.
    assert_eq!(value_sum(&l), -28_831_525_777);
    assert_eq!(
        [slice_sum(&l, 0), slice_sum(&l, 1), slice_sum(&l, 2)],
        [-206_998_942, -207_314_873, -207_258_701]
    );
    assert_eq!(l.info.format, "dicom");
    assert_eq!(l.info.modality.as_deref(), Some("CT"));
    assert!(l.info.has_patient_orientation);
    assert!(l.info.notes[0].starts_with("133 slices used"), "{:?}", l.info.notes);
}

#[test]
fn lidc_single_file_loads_its_series_and_reports() {
    let Some(data) = data_dir() else { return };
    let (l, report) = dicom::load_with_report(&data.join("lidc-idri-0001/1-050.dcm"), &LoadOptions::default()).unwrap();
    assert_eq!(l.volume.dims(), [512, 512, 133]);
    assert!(l.info.notes.iter().any(|n| n.contains("is one slice")), "{:?}", l.info.notes);
    assert_eq!(report.slices_used, 133);
    assert_eq!(report.series.len(), 1);
    assert_eq!(report.series[0].modality.as_deref(), Some("CT"));
}

#[test]
fn lidc_shuffled_names_and_junk_give_the_same_volume() {
    let Some(data) = data_dir() else { return };
    let src = data.join("lidc-idri-0001");
    let dir = scratch("shuffled");
    let nested = dir.join("a/b");
    fs::create_dir_all(&nested).unwrap();
    let mut files: Vec<PathBuf> = fs::read_dir(&src)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "dcm"))
        .collect();
    files.sort();
    for (n, f) in files.iter().enumerate() {
        // Names unrelated to position, some in a nested folder, no extension.
        let name = format!("IM{:05}", (n * 7919) % 1000);
        let to = if n % 3 == 0 { nested.join(name) } else { dir.join(name) };
        fs::copy(f, to).unwrap();
    }
    // Things a PACS export or a careless copy puts next to the images.
    let pyd = data.join("pydicom-test-files");
    fs::copy(pyd.join("reportsi.dcm"), dir.join("SR0001")).unwrap();
    fs::copy(pyd.join("rtplan.dcm"), dir.join("RT0001")).unwrap();
    fs::copy(pyd.join("dicomdirtests/DICOMDIR"), dir.join("DICOMDIR")).unwrap();
    fs::copy(pyd.join("README.txt"), dir.join("README.txt")).unwrap();
    fs::write(dir.join("empty"), b"").unwrap();
    fs::write(dir.join(".DS_Store"), b"\0\0\0\x01Bud1").unwrap();

    let l = load(&dir).unwrap();
    assert_eq!(l.volume.dims(), [512, 512, 133]);
    assert_eq!(value_sum(&l), -28_831_525_777);
    assert_eq!(slice_sum(&l, 0), -206_998_942);
    for ([i, j, k], hu) in LIDC_VOXELS {
        assert_eq!(l.volume.value(i, j, k), hu);
    }
    let notes = l.info.notes.join("\n");
    assert!(notes.contains("6 file(s) skipped"), "{notes}");
    assert!(notes.contains("DICOMDIR"), "{notes}");
    assert!(notes.contains("without an image"), "{notes}");
    assert!(notes.contains("not DICOM"), "{notes}");

    // The DICOMDIR itself, given as the input, loads the folder it sits in.
    let l2 = load(&dir.join("DICOMDIR")).unwrap();
    assert_eq!(l2.volume.dims(), [512, 512, 133]);
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn lidc_missing_slice_is_an_error_naming_the_gap() {
    let Some(data) = data_dir() else { return };
    let dir = scratch("missing");
    for e in fs::read_dir(data.join("lidc-idri-0001")).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        if name.ends_with(".dcm") && name != "1-067.dcm" {
            fs::copy(&p, dir.join(&name)).unwrap();
        }
    }
    let e = load(&dir).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e.kind, ErrorKind::Invalid(_)), "{msg}");
    assert!(msg.contains("1 slice(s) missing"), "{msg}");
    // 1-067 sits between 1-066 and 1-068 (positions run opposite to names).
    assert!(msg.contains("1-068.dcm") && msg.contains("1-066.dcm"), "{msg}");
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn lidc_truncated_slice_is_an_error_naming_the_file() {
    let Some(data) = data_dir() else { return };
    let dir = scratch("truncated");
    for n in 1..=5 {
        let name = format!("1-00{n}.dcm");
        fs::copy(data.join("lidc-idri-0001").join(&name), dir.join(&name)).unwrap();
    }
    let f = dir.join("1-003.dcm");
    let bytes = fs::read(&f).unwrap();
    fs::write(&f, &bytes[..bytes.len() / 2]).unwrap();
    let e = load(&dir).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::Truncated(_)), "{e}");
    assert!(e.path.ends_with("1-003.dcm"), "{e}");
    // The PixelData element claims 512·512·2 bytes the file no longer has.
    assert!(
        e.to_string().contains("(7FE0,0010)") && e.to_string().contains("524288 bytes"),
        "{e}"
    );
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn mixed_series_pick_the_largest_or_the_requested_one() {
    let Some(data) = data_dir() else { return };
    let dir = scratch("mixed");
    for n in 1..=6 {
        let name = format!("1-00{n}.dcm");
        fs::copy(data.join("lidc-idri-0001").join(&name), dir.join(&name)).unwrap();
    }
    let ct_small = data.join("pydicom-test-files/CT_small.dcm");
    write_series(&ct_small, &dir, "1.2.826.0.1.3680043.9.7777.1", 3, axial(1.25), |_, _| {});
    let l = load(&dir).unwrap();
    assert_eq!(l.volume.dims(), [512, 512, 6]);
    let notes = l.info.notes.join("\n");
    assert!(
        notes.contains("holds 2 series") && notes.contains("1.2.826.0.1.3680043.9.7777.1"),
        "{notes}"
    );

    let opts = LoadOptions {
        series: Some("1.2.826.0.1.3680043.9.7777".into()), // a unique prefix will do
        ..Default::default()
    };
    let l = brickcast_io::load(&dir, &opts).unwrap();
    assert_eq!(l.volume.dims(), [128, 128, 3]);
    assert_eq!(l.volume.geometry().spacing[2], 1.25);
    // CT_small: slope 1, intercept -1024 → the HU sum pydicom gives, per slice.
    assert_eq!(value_sum(&l), 3 * -1_950_906);

    let opts = LoadOptions {
        series: Some("9.9.9".into()),
        ..Default::default()
    };
    let e = brickcast_io::load(&dir, &opts).unwrap_err();
    assert!(e.to_string().contains("no series 9.9.9"), "{e}");
    // The kind carries the series to offer, without parsing the message.
    let ErrorKind::NoSuchSeries { wanted, available } = &e.kind else {
        panic!("{e:?}")
    };
    assert_eq!((wanted.as_str(), available.len()), ("9.9.9", 2));
    assert!(available.iter().any(|s| s.uid == "1.2.826.0.1.3680043.9.7777.1"), "{available:?}");
    let opts = LoadOptions {
        series: Some("1.".into()),
        ..Default::default()
    };
    let e = brickcast_io::load(&dir, &opts).unwrap_err();
    let ErrorKind::AmbiguousSeries { prefix, matches } = &e.kind else {
        panic!("{e:?}")
    };
    assert_eq!((prefix.as_str(), matches.len()), ("1.", 2), "{e}");
    let list = dicom::list_series(&dir).unwrap();
    assert_eq!(list.iter().map(|s| s.slices).collect::<Vec<_>>(), [6, 3]);
    fs::remove_dir_all(&dir).unwrap();
}

// ------------------------------------------------------------ transfer syntaxes

/// (file, pydicom: sum of values of one slice, min, max, value at (rows/3, cols/3)).
const CODECS: [(&str, i64, f64, f64, f64); 14] = [
    ("MR_small.dcm", 2_125_338, 127.0, 2145.0, 446.0),                  // explicit VR LE
    ("MR_small_implicit.dcm", 2_125_338, 127.0, 2145.0, 446.0),         // implicit VR LE
    ("MR_small_bigendian.dcm", 2_125_338, 127.0, 2145.0, 446.0),        // explicit VR BE
    ("MR_small_expb.dcm", 2_125_338, 127.0, 2145.0, 446.0),             // explicit VR BE
    ("MR_small_padded.dcm", 2_125_338, 127.0, 2145.0, 446.0),           // odd padding after PixelData
    ("MR_small_RLE.dcm", 2_125_338, 127.0, 2145.0, 446.0),              // RLE lossless
    ("MR_small_jp2klossless.dcm", 2_125_338, 127.0, 2145.0, 446.0),     // JPEG 2000 lossless
    ("MR_small_jpeg_ls_lossless.dcm", 2_125_338, 127.0, 2145.0, 446.0), // JPEG-LS lossless
    ("CT_small.dcm", -1_950_906, -896.0, 1167.0, 411.0),                // CT, intercept -1024
    ("693_J2KI.dcm", -270_617_240, -3995.0, 1812.0, 487.0),             // JPEG 2000, 14 bits stored, signed
    ("JPEGLSNearLossless_08.dcm", 25_000, 0.0, 255.0, 30.0),            // JPEG-LS near-lossless 8-bit
    ("JPEGLSNearLossless_16.dcm", 6_007_250, 0.0, 65535.0, 4095.0),     // JPEG-LS near-lossless 16-bit
    ("JPEG2000.dcm", 3_527_976, -30.0, 245.0, 21.0),                    // JPEG 2000 (lossy syntax)
    ("image_dfl.dcm", 33_322_688, 0.0, 255.0, 41.0),                    // deflated explicit VR LE
];

#[test]
fn transfer_syntaxes_decode_to_pydicom_values() {
    let Some(data) = data_dir() else { return };
    let pyd = data.join("pydicom-test-files");
    let mut failures = Vec::new();
    for (n, (file, sum, min, max, at)) in CODECS.iter().enumerate() {
        let dir = scratch(&format!("codec{n}"));
        write_series(
            &pyd.join(file),
            &dir,
            &format!("1.2.826.0.1.3680043.9.7778.{n}"),
            2,
            axial(2.0),
            |_, _| {},
        );
        match load(&dir) {
            Ok(l) => {
                let [w, h, d] = l.volume.dims();
                let got = (slice_sum(&l, 0), l.volume.value_range(), l.volume.value(w / 3, h / 3, 1));
                if d != 2 || got != (*sum, (*min, *max), *at) {
                    failures.push(format!("{file}: got {got:?}, pydicom {:?}", (sum, (min, max), at)));
                }
            }
            Err(e) => failures.push(format!("{file}: {e}")),
        }
        fs::remove_dir_all(&dir).unwrap();
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn undecodable_jpeg_is_a_clear_unsupported_error() {
    let Some(data) = data_dir() else { return };
    // 12-bit JPEG Extended (Process 2 & 4): jpeg-decoder has no 12-bit support.
    for file in ["JPGExtended.dcm", "JPEG-lossy.dcm"] {
        let dir = scratch("jpeg12");
        write_series(
            &data.join("pydicom-test-files").join(file),
            &dir,
            "1.2.826.0.1.3680043.9.7779",
            2,
            axial(2.0),
            |_, _| {},
        );
        let e = load(&dir).unwrap_err();
        assert!(matches!(e.kind, ErrorKind::Unsupported(_)), "{file}: {e}");
        assert!(e.to_string().contains("JPEG Extended"), "{file}: {e}");
        assert!(e.path.ends_with("s000.dcm") || e.path.ends_with("s001.dcm"), "{e}");
        fs::remove_dir_all(&dir).unwrap();
    }
}

// -------------------------------------------------------------- pixel semantics

#[test]
fn monochrome1_is_inverted_and_bits_stored_masked() {
    let Some(data) = data_dir() else { return };
    let mr = data.join("pydicom-test-files/MR_small.dcm");
    let dir = scratch("mono1");
    write_series(&mr, &dir, "1.2.826.0.1.3680043.9.7780", 2, axial(3.0), |o, _| {
        set(o, tags::PHOTOMETRIC_INTERPRETATION, VR::CS, "MONOCHROME1");
    });
    let l = load(&dir).unwrap();
    // Signed 16-bit: inverted = -1 - stored (the range's ends swap).
    assert_eq!(l.volume.value_range(), (-1.0 - 2145.0, -1.0 - 127.0));
    assert_eq!(slice_sum(&l, 0), -64 * 64 - 2_125_338);
    assert!(l.info.notes.iter().any(|n| n.contains("MONOCHROME1")));
    fs::remove_dir_all(&dir).unwrap();

    // 12 bits stored in 16 with garbage in the top nibble (overlay bits).
    let dir = scratch("bits12");
    write_series(&mr, &dir, "1.2.826.0.1.3680043.9.7781", 2, axial(3.0), |o, _| {
        let words: Vec<u16> = match o.get(tags::PIXEL_DATA).unwrap().value().primitive().unwrap() {
            PrimitiveValue::U16(w) => w.iter().map(|&v| v | 0xA000).collect(),
            PrimitiveValue::I16(w) => w.iter().map(|&v| v as u16 | 0xA000).collect(),
            PrimitiveValue::U8(b) => b.chunks(2).map(|c| u16::from_le_bytes([c[0], c[1]]) | 0xA000).collect(),
            other => panic!("unexpected PixelData {other:?}"),
        };
        set(o, tags::PIXEL_DATA, VR::OW, PrimitiveValue::U16(words.into()));
        set(o, tags::BITS_STORED, VR::US, 12u16);
        set(o, tags::HIGH_BIT, VR::US, 11u16);
        set(o, tags::PIXEL_REPRESENTATION, VR::US, 0u16);
    });
    let l = load(&dir).unwrap();
    assert_eq!(slice_sum(&l, 0), 2_125_338);
    assert_eq!(l.volume.value_range(), (127.0, 2145.0));
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn fractional_rescale_is_kept_exactly() {
    let Some(data) = data_dir() else { return };
    let dir = scratch("rescale");
    write_series(
        &data.join("pydicom-test-files/MR_small.dcm"),
        &dir,
        "1.2.826.0.1.3680043.9.7782",
        2,
        axial(1.0),
        |o, _| {
            set(o, tags::RESCALE_SLOPE, VR::DS, "0.5");
            set(o, tags::RESCALE_INTERCEPT, VR::DS, "-10.25");
        },
    );
    let l = load(&dir).unwrap();
    assert_eq!(l.volume.value_range(), (127.0 * 0.5 - 10.25, 2145.0 * 0.5 - 10.25));
    fs::remove_dir_all(&dir).unwrap();
}

// ------------------------------------------------------------------- geometry

#[test]
fn oblique_and_tilted_series_have_the_right_geometry() {
    let Some(data) = data_dir() else { return };
    let mr = data.join("pydicom-test-files/MR_small.dcm");
    // Oblique: rows along (cos 30°, sin 30°, 0), columns along -z.
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    let row = [c, s, 0.0];
    let col = [0.0, 0.0, -1.0];
    let n = [
        row[1] * col[2] - row[2] * col[1],
        row[2] * col[0] - row[0] * col[2],
        row[0] * col[1] - row[1] * col[0],
    ];
    let dir = scratch("oblique");
    write_series(
        &mr,
        &dir,
        "1.2.826.0.1.3680043.9.7783",
        4,
        |k| [5.0 + 1.5 * k as f64 * n[0], 6.0 + 1.5 * k as f64 * n[1], 7.0],
        |o, _| {
            set(
                o,
                tags::IMAGE_ORIENTATION_PATIENT,
                VR::DS,
                format!("{}\\{}\\{}\\{}\\{}\\{}", row[0], row[1], row[2], col[0], col[1], col[2]),
            );
        },
    );
    let l = load(&dir).unwrap();
    let g = l.volume.geometry();
    assert!((g.spacing[2] - 1.5).abs() < 1e-9, "{:?}", g.spacing);
    for (axis, want) in [row, col, n].iter().enumerate() {
        let got = g.direction.col(axis).to_array();
        for r in 0..3 {
            assert!((got[r] - want[r]).abs() < 1e-9, "axis {axis}: {got:?} vs {want:?}");
        }
    }
    fs::remove_dir_all(&dir).unwrap();

    // Gantry tilt: axial slices, each shifted 0.5 mm in y per 2 mm in z.
    let dir = scratch("tilt");
    write_series(
        &mr,
        &dir,
        "1.2.826.0.1.3680043.9.7784",
        5,
        |k| [0.0, 0.5 * k as f64, 2.0 * k as f64],
        |_, _| {},
    );
    let l = load(&dir).unwrap();
    assert!(l.info.notes.iter().any(|n| n.contains("tilt")), "{:?}", l.info.notes);
    for k in 0..5 {
        let p = l.volume.world_from_index([0.0, 0.0, k as f64]);
        assert!(
            (p.y - 0.5 * k as f64).abs() < 1e-9 && (p.z - 2.0 * k as f64).abs() < 1e-9,
            "slice {k}: {p:?}"
        );
    }
    fs::remove_dir_all(&dir).unwrap();
}

// ------------------------------------------------------------------ bad input

type Edit = Box<dyn Fn(&mut DefaultDicomObject, usize)>;
type Position = Box<dyn Fn(usize) -> [f64; 3]>;
/// A series of four slices that must fail: name, slice positions, an edit
/// of slice `k`, and what the error must say.
type BadSeries = (&'static str, Position, Edit, &'static str);

/// Each case is an error (not a panic) that says `want` and names the folder.
fn check_bad_series(cases: Vec<BadSeries>) {
    let Some(data) = data_dir() else { return };
    let mr = data.join("pydicom-test-files/MR_small.dcm");
    let uid = "1.2.826.0.1.3680043.9.7785";
    for (name, pos, edit, want) in cases {
        let dir = scratch(&format!("bad-{}", name.replace(' ', "-")));
        write_series(&mr, &dir, uid, 4, pos, edit);
        let r = catch_unwind(AssertUnwindSafe(|| load(&dir)));
        let e = match r {
            Ok(Ok(_)) => panic!("{name}: loaded a bad series"),
            Ok(Err(e)) => e,
            Err(_) => panic!("{name}: panicked"),
        };
        let msg = e.to_string();
        assert!(msg.contains(want), "{name}: {msg}");
        assert!(msg.contains(dir.to_str().unwrap()), "{name}: the error names no file: {msg}");
        fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn bad_series_grids_are_clear_errors() {
    check_bad_series(vec![
        (
            "sizes",
            Box::new(axial(1.0)),
            Box::new(|o, k| {
                if k == 1 {
                    set(o, tags::ROWS, VR::US, 32u16)
                }
            }),
            "different sizes",
        ),
        (
            "uneven",
            Box::new(|k| [0.0, 0.0, [0.0, 1.0, 2.0, 3.7][k]]),
            Box::new(|_, _| {}),
            "uneven spacing",
        ),
        (
            "duplicate",
            Box::new(|k| [0.0, 0.0, [0.0, 1.0, 1.0, 2.0][k]]),
            Box::new(|_, _| {}),
            "duplicate slice positions",
        ),
        (
            "orientation",
            Box::new(axial(1.0)),
            Box::new(|o, k| {
                if k == 2 {
                    set(o, tags::IMAGE_ORIENTATION_PATIENT, VR::DS, "1\\0\\0\\0\\0\\1")
                }
            }),
            "different ImageOrientationPatient",
        ),
        (
            "same position",
            Box::new(|_| [0.0; 3]),
            Box::new(|_, _| {}),
            "only one slice position",
        ),
        (
            "not a slice",
            Box::new(axial(1.0)),
            Box::new(|o, _| {
                o.remove_element(tags::IMAGE_POSITION_PATIENT);
            }),
            "no ImagePositionPatient",
        ),
    ]);
}

#[test]
fn bad_series_header_values_are_clear_errors() {
    check_bad_series(vec![
        (
            "nan spacing",
            Box::new(axial(1.0)),
            Box::new(|o, _| set(o, tags::PIXEL_SPACING, VR::DS, "NaN\\0.5")),
            "PixelSpacing",
        ),
        (
            "zero spacing",
            Box::new(axial(1.0)),
            Box::new(|o, _| set(o, tags::PIXEL_SPACING, VR::DS, "0\\0.5")),
            "PixelSpacing",
        ),
        (
            "negative spacing",
            Box::new(axial(1.0)),
            Box::new(|o, _| set(o, tags::PIXEL_SPACING, VR::DS, "-1\\0.5")),
            "PixelSpacing",
        ),
        (
            "slope 0",
            Box::new(axial(1.0)),
            Box::new(|o, _| set(o, tags::RESCALE_SLOPE, VR::DS, "0")),
            "RescaleSlope",
        ),
        (
            "bits",
            Box::new(axial(1.0)),
            Box::new(|o, _| set(o, tags::BITS_STORED, VR::US, 17u16)),
            "inconsistent BitsAllocated",
        ),
        (
            "bits 0",
            Box::new(axial(1.0)),
            Box::new(|o, _| set(o, tags::BITS_STORED, VR::US, 0u16)),
            "inconsistent BitsAllocated",
        ),
        (
            "dims",
            Box::new(axial(1.0)),
            Box::new(|o, _| set(o, tags::COLUMNS, VR::US, 65535u16)),
            "PixelData needs",
        ),
    ]);
}

#[test]
fn folders_without_images_are_errors() {
    let dir = scratch("empty");
    let e = load(&dir).unwrap_err();
    assert!(e.to_string().contains("no files"), "{e}");
    fs::write(dir.join("notes.txt"), "hello").unwrap();
    fs::write(dir.join("IM0001"), vec![0u8; 4096]).unwrap();
    let e = load(&dir).unwrap_err();
    assert!(e.to_string().contains("no DICOM image slices among 2 file(s)"), "{e}");
    fs::remove_dir_all(&dir).unwrap();

    let Some(data) = data_dir() else { return };
    let dir = scratch("nonimage");
    let pyd = data.join("pydicom-test-files");
    for f in [
        "reportsi.dcm",
        "rtplan.dcm",
        "test-SR.dcm",
        "waveform_ecg.dcm",
        "SC_rgb_rle.dcm",
        "rtdose_rle.dcm",
    ] {
        if pyd.join(f).exists() {
            fs::copy(pyd.join(f), dir.join(f)).unwrap();
        }
    }
    let e = load(&dir).unwrap_err();
    assert!(e.to_string().contains("no DICOM image slices"), "{e}");
    assert!(e.to_string().contains("without an image"), "{e}");
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn every_pydicom_test_file_loads_or_errs_cleanly() {
    let Some(data) = data_dir() else { return };
    let root = data.join("pydicom-test-files");
    let mut files = Vec::new();
    let mut stack = vec![root.clone()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                files.push(p);
            }
        }
    }
    files.sort();
    assert!(files.len() > 80, "only {} files", files.len());
    let mut panics = Vec::new();
    let (mut ok, mut err) = (0, 0);
    for f in files.iter().chain([&root, &root.join("dicomdirtests")]) {
        match catch_unwind(AssertUnwindSafe(|| load(f))) {
            Ok(Ok(_)) => ok += 1,
            Ok(Err(e)) => {
                err += 1;
                assert!(!e.to_string().is_empty());
            }
            Err(_) => panics.push(f.display().to_string()),
        }
    }
    eprintln!("pydicom test files: {ok} loaded, {err} clean errors, {} panics", panics.len());
    assert!(panics.is_empty(), "panicked on: {panics:?}");
}

// ---------------------------------------------------------------- multi-frame

/// An enhanced (functional-group) multi-frame file made from MR_small: four
/// frames stored out of position order, each frame = MR_small + 10·frame,
/// with a per-frame RescaleIntercept of -frame.
fn write_enhanced(src: &Path, to: &Path) {
    use dicom_core::value::DataSetSequence;
    use dicom_object::InMemDicomObject;
    let mut obj = dicom_object::open_file(src).unwrap();
    let words: Vec<i16> = match obj.get(tags::PIXEL_DATA).unwrap().value().primitive().unwrap() {
        PrimitiveValue::U16(w) => w.iter().map(|&v| v as i16).collect(),
        PrimitiveValue::I16(w) => w.to_vec(),
        PrimitiveValue::U8(b) => b.chunks(2).map(|c| i16::from_le_bytes([c[0], c[1]])).collect(),
        other => panic!("unexpected PixelData {other:?}"),
    };
    let frames: Vec<u16> = (0..4).flat_map(|f| words.iter().map(move |&v| (v + 10 * f) as u16)).collect();
    set(&mut obj, tags::PIXEL_DATA, VR::OW, PrimitiveValue::U16(frames.into()));
    set(&mut obj, tags::NUMBER_OF_FRAMES, VR::IS, "4");
    for t in [tags::IMAGE_POSITION_PATIENT, tags::IMAGE_ORIENTATION_PATIENT, tags::PIXEL_SPACING] {
        obj.remove_element(t);
    }
    let item = |elements: Vec<DataElement<InMemDicomObject>>| InMemDicomObject::from_element_iter(elements);
    let seq = |tag, items: Vec<InMemDicomObject>| DataElement::new(tag, VR::SQ, DataSetSequence::from(items));
    let shared = item(vec![
        seq(
            tags::PLANE_ORIENTATION_SEQUENCE,
            vec![item(vec![DataElement::new(
                tags::IMAGE_ORIENTATION_PATIENT,
                VR::DS,
                PrimitiveValue::from("1\\0\\0\\0\\1\\0"),
            )])],
        ),
        seq(
            tags::PIXEL_MEASURES_SEQUENCE,
            vec![item(vec![DataElement::new(
                tags::PIXEL_SPACING,
                VR::DS,
                PrimitiveValue::from("0.8\\0.9"),
            )])],
        ),
    ]);
    let z = [6.0, 0.0, 4.0, 2.0];
    let per_frame: Vec<InMemDicomObject> = (0..4)
        .map(|f| {
            item(vec![
                seq(
                    tags::PLANE_POSITION_SEQUENCE,
                    vec![item(vec![DataElement::new(
                        tags::IMAGE_POSITION_PATIENT,
                        VR::DS,
                        PrimitiveValue::from(format!("-5\\7\\{}", z[f])),
                    )])],
                ),
                seq(
                    tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE,
                    vec![item(vec![
                        DataElement::new(tags::RESCALE_INTERCEPT, VR::DS, PrimitiveValue::from(format!("{}", -(f as i32)))),
                        DataElement::new(tags::RESCALE_SLOPE, VR::DS, PrimitiveValue::from("1")),
                    ])],
                ),
            ])
        })
        .collect();
    obj.put(seq(tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE, vec![shared]));
    obj.put(seq(tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE, per_frame));
    obj.write_to_file(to).unwrap();
}

#[test]
fn enhanced_multiframe_uses_per_frame_positions_and_rescale() {
    let Some(data) = data_dir() else { return };
    let dir = scratch("enhanced");
    let file = dir.join("enhanced.dcm");
    write_enhanced(&data.join("pydicom-test-files/MR_small.dcm"), &file);
    let l = load(&file).unwrap();
    let g = l.volume.geometry();
    assert_eq!(l.volume.dims(), [64, 64, 4]);
    assert_eq!(g.spacing, [0.9, 0.8, 2.0]);
    assert_eq!(g.origin, [-5.0, 7.0, 0.0]);
    // Sorted by position: z = 0, 2, 4, 6 are frames 1, 3, 2, 0.
    for (k, f) in [1i64, 3, 2, 0].iter().enumerate() {
        assert_eq!(slice_sum(&l, k), 2_125_338 + (10 * f - f) * 64 * 64, "slice {k} (frame {f})");
    }
    assert_eq!(l.volume.mapping(), brickcast_core::ValueMapping::SIGNED16);
    fs::remove_dir_all(&dir).unwrap();
}

// ------------------------------------------------------------ mutation fuzzing

#[test]
fn mutated_dicom_files_never_panic() {
    let Some(data) = data_dir() else { return };
    let pyd = data.join("pydicom-test-files");
    let dir = scratch("mutate");
    let mut rng = support::Rng(0x9E37_79B9_7F4A_7C15);
    let mut outcomes = [0usize; 2];
    for src in [
        "MR_small.dcm",
        "CT_small.dcm",
        "MR_small_RLE.dcm",
        "MR_small_jp2klossless.dcm",
        "MR_small_jpeg_ls_lossless.dcm",
        "JPEG2000.dcm",
        "image_dfl.dcm",
    ] {
        // A valid two-slice series, then one slice corrupted per round.
        write_series(&pyd.join(src), &dir, "1.2.826.0.1.3680043.9.7790", 2, axial(1.0), |_, _| {});
        let original = fs::read(dir.join("s001.dcm")).unwrap();
        let t = std::time::Instant::now();
        for round in 0..150 {
            fs::write(dir.join("s001.dcm"), support::mutate(&original, &mut rng)).unwrap();
            match catch_unwind(AssertUnwindSafe(|| load(&dir))) {
                Ok(r) => outcomes[r.is_ok() as usize] += 1,
                Err(_) => {
                    let keep = std::env::temp_dir().join(format!("brickcast-panic-{src}-{round}.dcm"));
                    fs::copy(dir.join("s001.dcm"), &keep).unwrap();
                    panic!("panicked on a mutation of {src} (round {round}), kept as {}", keep.display());
                }
            }
        }
        eprintln!("{src}: {:.2} s", t.elapsed().as_secs_f64());
    }
    eprintln!("mutated DICOM series: {} loaded, {} clean errors", outcomes[1], outcomes[0]);
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn rt_dose_32_bit_multiframe_matches_pydicom() {
    let Some(data) = data_dir() else { return };
    // pydicom: 10×10×15 uint32 frames at GridFrameOffsetVector 0, 5, …, 70 mm,
    // DoseGridScaling 1e-6; dose min 0.795, max 1.254, sum 1519.91 Gy,
    // frame 2, row 5, column 3 = 0.98 Gy.
    for file in ["rtdose.dcm", "rtdose_expb.dcm"] {
        let l = load(&data.join("pydicom-test-files").join(file)).unwrap();
        let v = &l.volume;
        assert_eq!(v.dims(), [10, 10, 15], "{file}");
        assert_eq!(v.geometry().spacing, [10.0, 10.0, 5.0], "{file}");
        assert_eq!(v.geometry().origin, [189.43125, 199.43125, -761.87], "{file}");
        let step = v.mapping().scale;
        let (lo, hi) = v.value_range();
        assert!((lo - 0.795).abs() <= step && (hi - 1.254).abs() <= step, "{file}: {lo} {hi}");
        assert!((v.value(3, 5, 2) - 0.98).abs() <= step, "{file}");
        let sum: f64 = (0..1500).map(|n| v.value(n % 10, (n / 10) % 10, n / 100)).sum();
        assert!((sum - 1519.91).abs() <= 1500.0 * step, "{file}: {sum}");
    }
}

/// One explicit-VR little-endian element with a 2-byte length (hand-built files).
fn element(group: u16, elem: u16, vr: &[u8; 2], value: &[u8]) -> Vec<u8> {
    let mut b = [group.to_le_bytes(), elem.to_le_bytes()].concat();
    b.extend(vr);
    b.extend((value.len() as u16).to_le_bytes());
    b.extend(value);
    b
}

/// The 128-byte preamble, "DICM" and a file meta group naming `transfer_syntax`.
fn preamble_and_meta(transfer_syntax: &[u8]) -> Vec<u8> {
    let ts = element(2, 0x10, b"UI", transfer_syntax);
    let mut f = vec![0u8; 128];
    f.extend(b"DICM");
    f.extend(element(2, 0, b"UL", &(ts.len() as u32).to_le_bytes()));
    f.extend(ts);
    f
}

/// Regression (fuzz/corpus/dicom_series/oom-meta-unknown-vr-length): in the
/// file meta group, an element with an unknown VR (dicom-rs reads it as UN,
/// with a 4-byte length) claimed 775 MB. The length guard stopped at an
/// earlier element outside group 0002 and read unknown VRs with a 2-byte
/// length, so it let the file through, and dicom-object reserved and
/// zero-filled 775 MB for a UID. Now the guard walks the meta group as
/// dicom-object does and refuses the length.
#[test]
fn meta_element_with_unknown_vr_cannot_claim_more_than_the_file() {
    let dir = scratch("meta-unknown-vr");
    for (name, off_group) in [("IM0", false), ("IM1", true)] {
        let mut f = vec![0u8; 128];
        f.extend(b"DICM");
        f.extend([2, 0, 0, 0, b'U', b'L', 4, 0]);
        f.extend(60u32.to_le_bytes()); // (0002,0000) group length
        if off_group {
            // An element of another group inside the group length: dicom-object reads on.
            f.extend([0x02, 0x5d, 1, 0, b'O', b'B', 0, 0, 2, 0, 0, 0, 0, 1]);
        }
        f.extend([2, 0, 2, 0, b'U', 0xC9, 0, 0]);
        f.extend(775_040_560u32.to_le_bytes()); // (0002,0002), VR "U\xC9" = UN
        f.extend(b"1.2.840.10008.5.1.4.1.1.2\0");
        let p = dir.join(name);
        fs::write(&p, &f).unwrap();
        let msg = load(&p).unwrap_err().to_string();
        assert!(msg.contains(name) && msg.contains("claims 775040560 bytes"), "{msg}");
    }
}

/// Regression (fuzz/corpus/dicom_series/oom-fl-length-not-multiple-of-4): an
/// FL element of 10 bytes. dicom-parser reads 10 / 4 = 2 floats (8 bytes)
/// and parses on from inside the value, where the guard's walk (which skips
/// all 10 bytes) saw something else: the misread "element" after it made
/// dicom-object reserve 775 MB. The guard now refuses such lengths.
#[test]
fn binary_value_whose_length_is_not_a_multiple_of_its_size_is_malformed() {
    let dir = scratch("fl-misaligned");
    let mut f = preamble_and_meta(b"1.2.840.10008.1.2.1\0");
    f.extend(element(8, 0x103E, b"FL", b"fuzz seed "));
    // What dicom-parser reads next, two bytes into the value: "d " + this header.
    f.extend(element(0x20, 0x0D, b"UI", b"1.2.826.0.1.3680043.10.1083.2\0"));
    let p = dir.join("IM0");
    fs::write(&p, &f).unwrap();
    let msg = load(&p).unwrap_err().to_string();
    assert!(
        msg.contains("IM0") && msg.contains("(0008,103E) (FL) has 10 bytes, not a multiple of 4"),
        "{msg}"
    );
}

/// Regression (fuzz/corpus/dicom_series/oom-group-0000-not-padding): the
/// length guard took any group-0000 element for the start of trailing
/// padding (dicom-rs reads zero bytes as such elements) and stopped its walk
/// there; when no padding followed, dicom-object read on and trusted the
/// next length (775 MB reserved). An element of group 0000 that is not
/// followed by padding now makes the file malformed.
#[test]
fn group_0000_element_not_followed_by_padding_is_malformed() {
    let dir = scratch("group-0000");
    let mut f = preamble_and_meta(b"1.2.840.10008.1.2.1\0");
    f.extend(element(8, 0x60, b"CS", b"CT"));
    f.extend(element(0, 0, b"UL", &7u32.to_le_bytes()));
    // (0009,1010) OB claiming 775 MB, which the walk never reached.
    f.extend([9, 0, 0x10, 0x10, b'O', b'B', 0, 0]);
    f.extend(775_040_560u32.to_le_bytes());
    f.extend([1, 2, 3, 4]);
    let p = dir.join("IM0");
    fs::write(&p, &f).unwrap();
    let msg = load(&p).unwrap_err().to_string();
    assert!(msg.contains("IM0") && msg.contains("neither data nor trailing padding"), "{msg}");
}

/// Regression (fuzz/corpus/dicom_series/oom-nested-pixel-data, found by
/// CI's fuzzer): a PixelData element inside a sequence item (there after
/// a mutated item delimiter) claimed 4.2 GB. The guard took any PixelData
/// overrun for a truncated slice and let the header pass read the file,
/// but that pass stops before pixel data only at the top level, so
/// dicom-object reserved the claimed length. Only the data set's own pixel
/// data now counts as truncation; a nested one is a malformed header.
#[test]
fn pixel_data_nested_in_a_sequence_cannot_claim_more_than_the_file() {
    let dir = scratch("nested-pixel-data");
    let mut f = preamble_and_meta(b"1.2.840.10008.1.2.1\0");
    f.extend(element(8, 0x60, b"CS", b"CT"));
    // (0008,1115) SQ of undefined length, one item of undefined length.
    f.extend([8, 0, 0x15, 0x11, b'S', b'Q', 0, 0, 0xff, 0xff, 0xff, 0xff]);
    f.extend([0xfe, 0xff, 0x00, 0xe0, 0xff, 0xff, 0xff, 0xff]);
    f.extend([0xe0, 0x7f, 0x10, 0x00, b'O', b'B', 0, 0]);
    f.extend(838_860_800u32.to_le_bytes());
    f.extend([1, 2, 3, 4]);
    let p = dir.join("IM0");
    fs::write(&p, &f).unwrap();
    let msg = load(&p).unwrap_err().to_string();
    assert!(msg.contains("IM0") && msg.contains("claims 838860800 bytes"), "{msg}");
}

/// Regression (fuzz/corpus/dicom_series/oom-deflated-group-0000): the same
/// hole inside a Deflated Explicit VR Little Endian data set, where the
/// guard walks the inflated stream: it stopped at the group-0000 element
/// and let the file through, and dicom-object reserved 800 MiB for the
/// element after it. Such a deflated data set is now malformed.
#[test]
fn group_0000_element_inside_a_deflated_data_set_is_malformed() {
    use std::io::Write;
    let dir = scratch("deflated-group-0000");
    let mut data = element(8, 0x60, b"CS", b"CT");
    data.extend(element(0, 0, b"UL", &7u32.to_le_bytes()));
    data.extend([9, 0, 0x10, 0x10, b'O', b'B', 0, 0]);
    data.extend(838_860_800u32.to_le_bytes());
    data.extend([1, 2, 3, 4]);
    let mut z = flate2::write::DeflateEncoder::new(Vec::new(), flate2::Compression::default());
    z.write_all(&data).unwrap();
    let mut f = preamble_and_meta(b"1.2.840.10008.1.2.1.99");
    f.extend(z.finish().unwrap());
    let p = dir.join("IM0");
    fs::write(&p, &f).unwrap();
    let msg = load(&p).unwrap_err().to_string();
    assert!(msg.contains("IM0") && msg.contains("malformed deflated data set"), "{msg}");
}

/// Regression (fuzz/corpus/dicom_series/timeout-number-of-frames*, made by
/// hand while writing the fuzz targets, which had not reached it): a
/// 700-byte enhanced file claiming NumberOfFrames 2000000000, with its one
/// position in the shared functional groups, made the header pass build a
/// slice header per frame (minutes, then gigabytes). Frames are now bounded
/// by what the file can hold, and the file is truncated.
#[test]
fn number_of_frames_beyond_what_the_file_holds_is_a_fast_truncation_error() {
    use dicom_core::value::{DataSetSequence, PixelFragmentSequence};
    use dicom_object::{FileMetaTableBuilder, InMemDicomObject};
    let dir = scratch("frames-claim");
    fn put(obj: &mut InMemDicomObject, tag: dicom_core::Tag, vr: VR, v: impl Into<PrimitiveValue>) {
        obj.put(DataElement::new(tag, vr, v.into()));
    }
    let item = |elements: Vec<DataElement<InMemDicomObject>>| InMemDicomObject::from_element_iter(elements);
    let seq = |tag, items: Vec<InMemDicomObject>| DataElement::new(tag, VR::SQ, DataSetSequence::from(items));
    let one = |seq_tag, tag, v: &str| seq(seq_tag, vec![item(vec![DataElement::new(tag, VR::DS, PrimitiveValue::from(v))])]);
    let shared = item(vec![
        one(tags::PLANE_POSITION_SEQUENCE, tags::IMAGE_POSITION_PATIENT, "0\\0\\0"),
        one(
            tags::PLANE_ORIENTATION_SEQUENCE,
            tags::IMAGE_ORIENTATION_PATIENT,
            "1\\0\\0\\0\\1\\0",
        ),
        one(tags::PIXEL_MEASURES_SEQUENCE, tags::PIXEL_SPACING, "0.5\\0.5"),
    ]);
    let native = PrimitiveValue::U16((0..12u16).collect());
    let encapsulated = PixelFragmentSequence::new_fragments(vec![vec![0u8; 16]]);
    for (name, ts, pixels) in [
        (
            "native.dcm",
            "1.2.840.10008.1.2.1",
            DataElement::new(tags::PIXEL_DATA, VR::OW, native),
        ),
        (
            "rle.dcm",
            "1.2.840.10008.1.2.5",
            DataElement::new(tags::PIXEL_DATA, VR::OB, encapsulated),
        ),
    ] {
        let mut obj = InMemDicomObject::new_empty();
        put(&mut obj, tags::SOP_CLASS_UID, VR::UI, "1.2.840.10008.5.1.4.1.1.2.1");
        put(&mut obj, tags::SOP_INSTANCE_UID, VR::UI, "1.2.3.4.1");
        put(&mut obj, tags::SERIES_INSTANCE_UID, VR::UI, "1.2.3.4");
        put(&mut obj, tags::SAMPLES_PER_PIXEL, VR::US, PrimitiveValue::from(1u16));
        put(&mut obj, tags::PHOTOMETRIC_INTERPRETATION, VR::CS, "MONOCHROME2");
        put(&mut obj, tags::NUMBER_OF_FRAMES, VR::IS, "2000000000");
        put(&mut obj, tags::ROWS, VR::US, PrimitiveValue::from(3u16));
        put(&mut obj, tags::COLUMNS, VR::US, PrimitiveValue::from(4u16));
        put(&mut obj, tags::BITS_ALLOCATED, VR::US, PrimitiveValue::from(16u16));
        put(&mut obj, tags::BITS_STORED, VR::US, PrimitiveValue::from(16u16));
        put(&mut obj, tags::HIGH_BIT, VR::US, PrimitiveValue::from(15u16));
        put(&mut obj, tags::PIXEL_REPRESENTATION, VR::US, PrimitiveValue::from(0u16));
        obj.put(seq(tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE, vec![shared.clone()]));
        obj.put(pixels);
        let meta = FileMetaTableBuilder::new()
            .transfer_syntax(ts)
            .media_storage_sop_class_uid("1.2.840.10008.5.1.4.1.1.2.1")
            .media_storage_sop_instance_uid("1.2.3.4.1");
        let p = dir.join(name);
        obj.with_meta(meta).unwrap().write_to_file(&p).unwrap();
        let t = std::time::Instant::now();
        let e = load(&p).unwrap_err();
        assert!(matches!(e.kind, ErrorKind::Truncated(_)), "{name}: {e}");
        assert!(e.to_string().contains(name), "{e}");
        assert!(t.elapsed().as_secs_f64() < 5.0, "{name}: {:?}", t.elapsed());
    }
}

/// Two-slice series of `rows`×`cols` 16-bit slices in transfer syntax `ts`,
/// each with the PixelData `pixels` (for the RLE regressions below).
fn write_tiny_series(dir: &Path, ts: &str, rows: u16, cols: u16, pixels: impl Fn() -> DataElement<dicom_object::InMemDicomObject>) {
    use dicom_object::{FileMetaTableBuilder, InMemDicomObject};
    fn put(obj: &mut InMemDicomObject, tag: dicom_core::Tag, vr: VR, v: impl Into<PrimitiveValue>) {
        obj.put(DataElement::new(tag, vr, v.into()));
    }
    for k in 0..2u16 {
        let uid = format!("1.2.3.5.{k}");
        let mut obj = InMemDicomObject::new_empty();
        put(&mut obj, tags::SOP_CLASS_UID, VR::UI, "1.2.840.10008.5.1.4.1.1.4");
        put(&mut obj, tags::SOP_INSTANCE_UID, VR::UI, uid.as_str());
        put(&mut obj, tags::SERIES_INSTANCE_UID, VR::UI, "1.2.3.5");
        put(&mut obj, tags::IMAGE_POSITION_PATIENT, VR::DS, format!("0\\0\\{k}").as_str());
        put(&mut obj, tags::IMAGE_ORIENTATION_PATIENT, VR::DS, "1\\0\\0\\0\\1\\0");
        put(&mut obj, tags::SAMPLES_PER_PIXEL, VR::US, PrimitiveValue::from(1u16));
        put(&mut obj, tags::PHOTOMETRIC_INTERPRETATION, VR::CS, "MONOCHROME2");
        put(&mut obj, tags::ROWS, VR::US, PrimitiveValue::from(rows));
        put(&mut obj, tags::COLUMNS, VR::US, PrimitiveValue::from(cols));
        put(&mut obj, tags::BITS_ALLOCATED, VR::US, PrimitiveValue::from(16u16));
        put(&mut obj, tags::BITS_STORED, VR::US, PrimitiveValue::from(16u16));
        put(&mut obj, tags::HIGH_BIT, VR::US, PrimitiveValue::from(15u16));
        put(&mut obj, tags::PIXEL_REPRESENTATION, VR::US, PrimitiveValue::from(0u16));
        obj.put(pixels());
        let meta = FileMetaTableBuilder::new()
            .transfer_syntax(ts)
            .media_storage_sop_class_uid("1.2.840.10008.5.1.4.1.1.4")
            .media_storage_sop_instance_uid(uid.as_str());
        obj.with_meta(meta).unwrap().write_to_file(dir.join(format!("IM{k}"))).unwrap();
    }
}

/// An RLE fragment: the 64-byte header (`segments`, offsets 64, 64 + half),
/// then `body` bytes of literal runs.
fn rle_fragment(segments: u32, body: usize) -> Vec<u8> {
    let mut f = vec![0u8; 64 + body];
    f[0..4].copy_from_slice(&segments.to_le_bytes());
    f[4..8].copy_from_slice(&64u32.to_le_bytes());
    f[8..12].copy_from_slice(&(64 + body as u32 / 2).to_le_bytes());
    f
}

/// Regression (fuzz/corpus/dicom_series/oom-rle-header-segment-count and
/// crash-rle-header-segments): dicom-rs's RLE decoder allocates by the
/// segment count in a frame's RLE header before checking it (2 GB for a
/// 92-byte fragment), then indexes past the fragment. Checked first now.
#[test]
fn rle_header_with_an_absurd_segment_count_is_an_error() {
    use dicom_core::value::PixelFragmentSequence;
    let dir = scratch("rle-segments");
    let fragment = || {
        let mut f = rle_fragment(536_870_914, 28);
        f.truncate(92);
        DataElement::new(tags::PIXEL_DATA, VR::OB, PixelFragmentSequence::new_fragments(vec![f]))
    };
    write_tiny_series(&dir, "1.2.840.10008.1.2.5", 3, 4, fragment);
    let msg = load(&dir).unwrap_err().to_string();
    // Files decode in parallel and the first error stops the rest, so the
    // file named is whichever failed first: either of the two is right.
    assert!(
        ["IM0", "IM1"].iter().any(|f| msg.contains(f)) && msg.contains("RLE header declares 536870914 segments"),
        "{msg}"
    );
}

/// Regression (found while writing the fuzz targets): an RLE series claiming
/// 65535×65535 slices in 100-byte files had its 17 GB volume buffer
/// allocated before decoding failed. RLE cannot expand more than 64×, so the
/// claim is checked against the file size first.
#[test]
fn compressed_frames_larger_than_their_coding_allows_are_truncated() {
    use dicom_core::value::PixelFragmentSequence;
    let dir = scratch("rle-claim");
    let fragment = || {
        DataElement::new(
            tags::PIXEL_DATA,
            VR::OB,
            PixelFragmentSequence::new_fragments(vec![rle_fragment(2, 36)]),
        )
    };
    write_tiny_series(&dir, "1.2.840.10008.1.2.5", 65535, 65535, fragment);
    let t = std::time::Instant::now();
    let e = load(&dir).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::Truncated(_)), "{e}");
    assert!(e.to_string().contains("65535×65535 need at least"), "{e}");
    assert!(t.elapsed().as_secs_f64() < 5.0, "{:?}", t.elapsed());
    // The same files at a size their bytes can hold reach the decoder.
    let dir = scratch("rle-fits");
    write_tiny_series(&dir, "1.2.840.10008.1.2.5", 3, 4, fragment);
    let e = load(&dir).unwrap_err().to_string();
    assert!(!e.contains("need at least"), "{e}");
}

/// Appends `bytes` to the file at `p`.
fn append(p: &Path, bytes: &[u8]) {
    use std::io::Write;
    fs::OpenOptions::new().append(true).open(p).unwrap().write_all(bytes).unwrap();
}

#[test]
fn trailing_padding_after_the_data_set_is_read_not_a_lost_slice() {
    let Some(data) = data_dir() else { return };
    let src = data.join("lidc-idri-0001");
    let reference = load(&src).unwrap();
    let dir = scratch("padded");
    let mut names: Vec<_> = fs::read_dir(&src)
        .unwrap()
        .flatten()
        .map(|e| e.file_name())
        .filter(|n| n.to_string_lossy().ends_with(".dcm"))
        .collect();
    names.sort();
    for n in &names {
        fs::copy(src.join(n), dir.join(n)).unwrap();
    }
    // Zero bytes of odd length (dicom-rs read them as elements and failed at
    // the end), a (FFFC,FFFC) padding element that lies about its length, and
    // padding after a last slice, where a lost slice leaves no gap.
    append(&dir.join(&names[0]), &vec![0u8; 2_400_003]);
    let mut fffc = b"\xfc\xff\xfc\xffOB\x00\x00\x00\xca\x9a\x3b".to_vec();
    fffc.extend([7u8; 301]);
    append(&dir.join(&names[1]), &fffc);
    append(&dir.join(names.last().unwrap()), &vec![0u8; 1001]);
    let padded = load(&dir).unwrap();
    assert_eq!(padded.volume.dims(), reference.volume.dims());
    assert_eq!(value_sum(&padded), value_sum(&reference));
    assert_eq!(padded.info.warnings().count(), 0, "{:?}", padded.info.notes);
    // Pydicom's explicit-VR CT_small: the header pass no longer calls it malformed.
    let ct = scratch("padded-ct");
    fs::copy(data.join("pydicom-test-files/CT_small.dcm"), ct.join("a.dcm")).unwrap();
    append(&ct.join("a.dcm"), &[0u8; 100_001]);
    let err = load(&ct.join("a.dcm")).unwrap_err().to_string();
    assert!(!err.contains("malformed") && err.contains("single"), "{err}");
    fs::remove_dir_all(dir).unwrap();
    fs::remove_dir_all(ct).unwrap();
}

#[test]
fn unreadable_slice_file_is_a_warning_not_silence() {
    let Some(data) = data_dir() else { return };
    let src = data.join("lidc-idri-0001");
    let dir = scratch("unreadable");
    let mut names: Vec<_> = fs::read_dir(&src)
        .unwrap()
        .flatten()
        .map(|e| e.file_name())
        .filter(|n| n.to_string_lossy().ends_with(".dcm"))
        .collect();
    names.sort();
    for n in &names {
        fs::copy(src.join(n), dir.join(n)).unwrap();
    }
    // The last slice with junk after it: dropped, and the stack has no gap.
    append(&dir.join(names.last().unwrap()), &[0x5a; 1001]);
    let l = load(&dir).unwrap();
    assert_eq!(l.volume.dims()[2], names.len() - 1);
    let w: Vec<&str> = l.info.warnings().collect();
    assert_eq!(w.len(), 1, "{:?}", l.info.notes);
    assert!(w[0].contains("missing slices"), "{w:?}");
    fs::remove_dir_all(dir).unwrap();
}
