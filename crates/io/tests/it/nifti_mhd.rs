//! NIfTI and MetaImage: the cross-format check on real data (the same CT as a
//! DICOM series, NIfTI, NRRD and MetaImage must load to identical voxels and
//! geometry), and hand-made bad files, each a clear error naming the file.
//!
//! The cross-format files are written by SimpleITK 2.5.8
//! (`scripts/make-crossformat-data.py`, run here when `data/crossformat/` is
//! missing; it makes its own venv). Without `data/` or without network for
//! that venv, those tests print a note and pass; the bad-input tests need no
//! data.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::support;

use brickcast_io::{ErrorKind, LoadOptions, Loaded};

fn data_dir() -> Option<PathBuf> {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data");
    if !d.join("lidc-idri-0001").is_dir() {
        eprintln!("note: data/ is absent, test skipped (run scripts/fetch-sample-data.sh)");
        return None;
    }
    Some(d)
}

/// `data/crossformat`, generating it with SimpleITK if needed.
fn crossformat() -> Option<PathBuf> {
    let data = data_dir()?;
    let out = data.join("crossformat");
    // Tests run in parallel: one generates, the others wait for it.
    static GENERATE: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _one_at_a_time = GENERATE.lock().unwrap_or_else(|e| e.into_inner());
    if !out.join(".complete").exists() {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/make-crossformat-data.py");
        let ok = std::process::Command::new("python3")
            .arg(&script)
            .arg(&data)
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        if !ok || !out.join(".complete").exists() {
            eprintln!("note: could not make data/crossformat (SimpleITK unavailable?), test skipped");
            return None;
        }
    }
    Some(out)
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("brickcast-nifti-mhd-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

fn load(p: &Path) -> Result<Loaded, brickcast_io::Error> {
    brickcast_io::load(p, &LoadOptions::default())
}

fn load_frame(p: &Path, frame: usize) -> Result<Loaded, brickcast_io::Error> {
    brickcast_io::load(
        p,
        &LoadOptions {
            frame: Some(frame),
            ..Default::default()
        },
    )
}

/// Largest distance (mm) between where two volumes put the eight corner voxels.
fn corner_distance(a: &Loaded, b: &Loaded) -> f64 {
    let d = a.volume.dims();
    let mut worst = 0.0f64;
    for c in 0..8 {
        let ijk = [0, 1, 2].map(|ax| if c >> ax & 1 == 1 { (d[ax] - 1) as f64 } else { 0.0 });
        let (p, q) = (a.volume.world_from_index(ijk), b.volume.world_from_index(ijk));
        worst = worst.max(((p.x - q.x).powi(2) + (p.y - q.y).powi(2) + (p.z - q.z).powi(2)).sqrt());
    }
    worst
}

// ------------------------------------------------------------ cross-format

#[test]
fn the_same_ct_in_every_format_loads_identically() {
    let Some(x) = crossformat() else { return };
    let dicom = load(&x.join("../lidc-idri-0001")).unwrap();
    for name in [
        "lidc.nii",
        "lidc.nii.gz",
        "lidc.hdr",
        "lidc.img",
        "lidc.nrrd",
        "lidc.mhd",
        "lidc_z.mhd",
        "lidc.mha",
    ] {
        let l = load(&x.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(l.volume.dims(), dicom.volume.dims(), "{name}");
        // Identical voxels: the same stored samples and the same mapping (HU exact).
        assert_eq!(l.volume.mapping(), dicom.volume.mapping(), "{name}");
        assert!(l.volume.data() == dicom.volume.data(), "{name}: voxels differ");
        // Identical geometry within 1e-4 mm (NIfTI stores its affine in f32).
        let (g, h) = (l.volume.geometry(), dicom.volume.geometry());
        for a in 0..3 {
            assert!(
                (g.spacing[a] - h.spacing[a]).abs() < 1e-6,
                "{name}: spacing {:?} vs {:?}",
                g.spacing,
                h.spacing
            );
            assert!(
                (g.origin[a] - h.origin[a]).abs() < 1e-4,
                "{name}: origin {:?} vs {:?}",
                g.origin,
                h.origin
            );
        }
        let far = corner_distance(&l, &dicom);
        assert!(far < 1e-4, "{name}: corners differ by {far} mm");
        assert!(l.info.has_patient_orientation, "{name}");
    }
}

/// What SimpleITK says about `oblique.*` (oblique.json).
struct Oblique {
    spacing: [f64; 3],
    origin: [f64; 3],
    direction: [[f64; 3]; 3],
    values: Vec<f64>,
    last: [f64; 3],
}

fn oblique(x: &Path) -> Oblique {
    // A tiny reader for the flat JSON the script writes (no serde_json dependency).
    let text = fs::read_to_string(x.join("oblique.json")).unwrap();
    let field = |k: &str| -> Vec<f64> {
        let start = text.find(&format!("\"{k}\"")).unwrap();
        let open = start + text[start..].find('[').unwrap();
        let close = open + text[open..].find(']').unwrap();
        text[open + 1..close].split(',').map(|v| v.trim().parse().unwrap()).collect()
    };
    let d = field("direction_row_major");
    let v3 = |v: Vec<f64>| [v[0], v[1], v[2]];
    Oblique {
        spacing: v3(field("spacing")),
        origin: v3(field("origin")),
        direction: [[d[0], d[1], d[2]], [d[3], d[4], d[5]], [d[6], d[7], d[8]]],
        values: field("values_i_fastest"),
        last: v3(field("world_of_last_voxel")),
    }
}

#[test]
fn oblique_geometry_matches_simpleitk_in_every_format() {
    let Some(x) = crossformat() else { return };
    let want = oblique(&x);
    for name in ["oblique.nii.gz", "oblique.nrrd", "oblique.mhd", "oblique.mha"] {
        let l = load(&x.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        let g = l.volume.geometry();
        assert_eq!(l.volume.dims(), [3, 4, 5], "{name}");
        for r in 0..3 {
            assert!((g.spacing[r] - want.spacing[r]).abs() < 1e-6, "{name}: spacing {:?}", g.spacing);
            assert!((g.origin[r] - want.origin[r]).abs() < 1e-4, "{name}: origin {:?}", g.origin);
            for c in 0..3 {
                assert!(
                    (g.direction.m[r][c] - want.direction[r][c]).abs() < 1e-6,
                    "{name}: direction {:?}",
                    g.direction.m
                );
            }
        }
        let p = l.volume.world_from_index([2.0, 3.0, 4.0]);
        let far = ((p.x - want.last[0]).powi(2) + (p.y - want.last[1]).powi(2) + (p.z - want.last[2]).powi(2)).sqrt();
        assert!(far < 1e-4, "{name}: last voxel {p:?} vs {:?}", want.last);
        let got: Vec<f64> = (0..60).map(|n| l.volume.value(n % 3, (n / 3) % 4, n / 12)).collect();
        assert_eq!(got, want.values, "{name}");
    }
}

#[test]
fn four_d_files_pick_a_frame() {
    let Some(x) = crossformat() else { return };
    let want = oblique(&x).values;
    for name in ["four_d.nii.gz", "four_d.mhd"] {
        for t in 0..3 {
            let l = load_frame(&x.join(name), t).unwrap();
            let step = l.volume.mapping().scale;
            for n in [0usize, 7, 59] {
                let v = l.volume.value(n % 3, (n / 3) % 4, n / 12);
                let expect = (want[n] + 0.5) * (t + 1) as f64;
                assert!((v - expect).abs() <= step, "{name} t={t} voxel {n}: {v} vs {expect}");
            }
            assert!(l.info.notes.iter().any(|n| n.contains("3 volumes")), "{name}");
        }
        let e = load_frame(&x.join(name), 3).unwrap_err();
        assert!(e.to_string().contains("frame 3 requested"), "{name}: {e}");
    }
}

// ------------------------------------------------------- hand-made NIfTI files

/// A NIfTI-1 header (little endian) for `dims` of `datatype`, qform from pixdim.
fn nifti_header(dims: &[u16], datatype: i16, bitpix: i16, pixdim: [f32; 3]) -> Vec<u8> {
    let mut h = vec![0u8; 352];
    h[0..4].copy_from_slice(&348i32.to_le_bytes());
    let mut dim = [1u16; 8];
    dim[0] = dims.len() as u16;
    dim[1..=dims.len()].copy_from_slice(dims);
    for (i, d) in dim.iter().enumerate() {
        h[40 + 2 * i..42 + 2 * i].copy_from_slice(&d.to_le_bytes());
    }
    h[70..72].copy_from_slice(&datatype.to_le_bytes());
    h[72..74].copy_from_slice(&bitpix.to_le_bytes());
    for (i, p) in [1.0f32, pixdim[0], pixdim[1], pixdim[2], 1.0, 1.0, 1.0, 1.0].iter().enumerate() {
        h[76 + 4 * i..80 + 4 * i].copy_from_slice(&p.to_le_bytes());
    }
    h[108..112].copy_from_slice(&352f32.to_le_bytes());
    h[252..254].copy_from_slice(&1i16.to_le_bytes()); // qform_code: scanner
    h[344..348].copy_from_slice(b"n+1\0");
    h
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

fn i16_bytes(n: usize) -> Vec<u8> {
    (0..n).flat_map(|v| ((v % 4000) as i16 - 1000).to_le_bytes()).collect()
}

#[test]
fn hand_made_nifti_loads_with_scaling_and_frames() {
    let dir = scratch("nifti-ok");
    let mut file = nifti_header(&[4, 3, 2], 4, 16, [0.5, 0.25, 3.0]);
    // scl_slope 1, scl_inter -1024: still exact SIGNED16 HU.
    file[112..116].copy_from_slice(&1f32.to_le_bytes());
    file[116..120].copy_from_slice(&(-1024f32).to_le_bytes());
    file.extend(i16_bytes(24));
    fs::write(dir.join("a.nii"), &file).unwrap();
    let l = load(&dir.join("a.nii")).unwrap();
    assert_eq!(l.volume.dims(), [4, 3, 2]);
    assert_eq!(l.volume.mapping(), brickcast_core::ValueMapping::SIGNED16);
    assert_eq!(l.volume.value(1, 0, 0), -1000.0 + 1.0 - 1024.0);
    assert_eq!(l.volume.geometry().spacing, [0.5, 0.25, 3.0]);
    // qform with a zero quaternion: RAS identity = LPS with x and y flipped.
    assert_eq!(
        l.volume.geometry().direction.m,
        [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]
    );
    fs::write(dir.join("a.nii.gz"), gzip(&file)).unwrap();
    assert!(load(&dir.join("a.nii.gz")).unwrap().volume.data() == l.volume.data());

    // Fractional slope on int16: exact through the mapping.
    file[112..116].copy_from_slice(&0.5f32.to_le_bytes());
    file[116..120].copy_from_slice(&0.25f32.to_le_bytes());
    fs::write(dir.join("b.nii"), &file).unwrap();
    let l = load(&dir.join("b.nii")).unwrap();
    assert_eq!(l.volume.value(1, 0, 0), (-1000.0 + 1.0) * 0.5 + 0.25);

    // 4D: frame 1 of 2.
    let mut four = nifti_header(&[4, 3, 2, 2], 4, 16, [1.0, 1.0, 1.0]);
    four.extend(i16_bytes(48));
    fs::write(dir.join("c.nii"), &four).unwrap();
    let l = load_frame(&dir.join("c.nii"), 1).unwrap();
    assert_eq!(l.volume.value(0, 0, 0), 24.0 - 1000.0);
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_nifti_files_are_clear_errors() {
    let dir = scratch("nifti-bad");
    let good = {
        let mut f = nifti_header(&[4, 3, 2], 4, 16, [1.0, 1.0, 1.0]);
        f.extend(i16_bytes(24));
        f
    };
    let patch = |at: usize, bytes: &[u8]| {
        let mut f = good.clone();
        f[at..at + bytes.len()].copy_from_slice(bytes);
        f
    };
    let mut huge = nifti_header(&[32768, 32768, 8], 4, 16, [1.0, 1.0, 1.0]);
    huge.extend(i16_bytes(100));
    let mut too_big = nifti_header(&[65535, 65535, 65535], 4, 16, [1.0, 1.0, 1.0]);
    too_big.extend(i16_bytes(10));
    let mut five_d = nifti_header(&[4, 3, 1, 1, 2], 4, 16, [1.0, 1.0, 1.0]);
    five_d.extend(i16_bytes(24));
    let mut nifti2 = good.clone();
    nifti2[0..4].copy_from_slice(&540i32.to_le_bytes());
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("truncated.nii", good[..good.len() - 10].to_vec(), "truncated"),
        ("dims-lie.nii", patch(44, &9u16.to_le_bytes()), "need"),
        ("short-header.nii", good[..200].to_vec(), "348 bytes"),
        ("nan-spacing.nii", patch(80, &f32::NAN.to_le_bytes()), "pixdim[1]"),
        ("zero-spacing.nii", patch(84, &0f32.to_le_bytes()), "pixdim[2]"),
        ("negative-spacing.nii", patch(88, &(-2f32).to_le_bytes()), "pixdim[3]"),
        ("rgb.nii", patch(70, &128i16.to_le_bytes()), "RGB"),
        ("bitpix.nii", patch(72, &8i16.to_le_bytes()), "bitpix"),
        ("analyze.nii", patch(344, b"\0\0\0\0"), "ANALYZE"),
        ("nifti2.nii", nifti2, "NIfTI-2"),
        ("too-big.nii", too_big, "too large"),
        ("vox-offset.nii", patch(108, &12f32.to_le_bytes()), "vox_offset"),
        ("five-d.nii", five_d, "5-D"),
        // Header promises 16 GiB; 200 compressed bytes cannot hold it.
        ("bomb.nii.gz", gzip(&huge), "compressed bytes can hold"),
        ("not-gzip.nii.gz", [&[0x1f, 0x8b][..], &good[2..]].concat(), "gzip"),
    ];
    crate::support::assert_clear_errors(&dir, cases);
    // A sane header followed by 64 MiB of junk: only the promised bytes are read.
    let mut tail = good.clone();
    tail.extend(vec![0u8; 64 << 20]);
    fs::write(dir.join("tail.nii.gz"), gzip(&tail)).unwrap();
    let l = load(&dir.join("tail.nii.gz")).unwrap();
    assert_eq!(l.volume.dims(), [4, 3, 2]);
    fs::remove_dir_all(&dir).unwrap();
}

// ---------------------------------------------------- hand-made MetaImage files

fn mhd(extra: &str, data_file: &str) -> String {
    format!(
        "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\n{extra}DimSize = 4 3 2\nElementType = MET_SHORT\nElementDataFile = {data_file}\n"
    )
}

fn zlib(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

#[test]
fn hand_made_metaimage_variants_load() {
    let dir = scratch("mhd-ok");
    let data = i16_bytes(24);
    fs::write(dir.join("v.raw"), &data).unwrap();
    let be: Vec<u8> = data.chunks(2).flat_map(|c| [c[1], c[0]]).collect();
    fs::write(dir.join("be.raw"), &be).unwrap();
    let mut headed = vec![7u8; 100];
    headed.extend(&data);
    fs::write(dir.join("headed.raw"), &headed).unwrap();
    fs::write(dir.join("v.zraw"), zlib(&data)).unwrap();
    let tm = "TransformMatrix = 0 1 0 -1 0 0 0 0 1\nOffset = 1 2 3\nElementSpacing = 0.5 0.6 0.7\n";
    let files = [
        ("plain.mhd", mhd(tm, "v.raw")),
        (
            "be.mhd",
            mhd(tm, "be.raw").replace("BinaryDataByteOrderMSB = False", "BinaryDataByteOrderMSB = True"),
        ),
        ("headed.mhd", mhd(&format!("{tm}HeaderSize = 100\n"), "headed.raw")),
        ("tail.mhd", mhd(&format!("{tm}HeaderSize = -1\n"), "headed.raw")),
        ("z.mhd", mhd(&format!("{tm}CompressedData = True\n"), "v.zraw")),
    ];
    let reference = {
        fs::write(dir.join(files[0].0), &files[0].1).unwrap();
        load(&dir.join(files[0].0)).unwrap()
    };
    let g = reference.volume.geometry();
    // Column-major: (0 1 0) is the i axis, (-1 0 0) the j axis.
    assert_eq!(g.direction.col(0).to_array(), [0.0, 1.0, 0.0]);
    assert_eq!(g.direction.col(1).to_array(), [-1.0, 0.0, 0.0]);
    assert_eq!(g.origin, [1.0, 2.0, 3.0]);
    assert_eq!(g.spacing, [0.5, 0.6, 0.7]);
    assert_eq!(reference.volume.value(1, 0, 0), -999.0);
    for (name, text) in &files[1..] {
        fs::write(dir.join(name), text).unwrap();
        let l = load(&dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(l.volume.data() == reference.volume.data(), "{name}");
        assert_eq!(l.volume.geometry(), g, "{name}");
    }
    // .mha: the header, then the voxels (LOCAL); zlib-compressed too.
    let mut mha = mhd(tm, "LOCAL").into_bytes();
    mha.extend(&data);
    fs::write(dir.join("a.mha"), &mha).unwrap();
    assert!(load(&dir.join("a.mha")).unwrap().volume.data() == reference.volume.data());
    let mut mha = mhd(&format!("{tm}CompressedData = True\n"), "LOCAL").into_bytes();
    mha.extend(zlib(&data));
    fs::write(dir.join("z.mha"), &mha).unwrap();
    assert!(load(&dir.join("z.mha")).unwrap().volume.data() == reference.volume.data());
    // No TransformMatrix: AnatomicalOrientation decides (LPS → all axes flipped).
    fs::write(dir.join("ao.mhd"), mhd("AnatomicalOrientation = LPS\n", "v.raw")).unwrap();
    let l = load(&dir.join("ao.mhd")).unwrap();
    assert_eq!(
        l.volume.geometry().direction.m,
        [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]
    );
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_metaimage_files_are_clear_errors() {
    let dir = scratch("mhd-bad");
    fs::write(dir.join("v.raw"), i16_bytes(24)).unwrap();
    fs::write(dir.join("short.raw"), i16_bytes(20)).unwrap();
    fs::write(dir.join("bomb.zraw"), zlib(&[0u8; 10])).unwrap();
    fs::write(dir.join("junk.zraw"), b"this is not zlib data at all").unwrap();
    let cases: Vec<(&str, String, &str)> = vec![
        ("short.mhd", mhd("", "short.raw"), "truncated"),
        ("missing.mhd", mhd("", "nope.raw"), "nope.raw"),
        ("neg.mhd", mhd("ElementSpacing = -1 1 1\n", "v.raw"), "ElementSpacing"),
        ("zero.mhd", mhd("ElementSpacing = 1 0 1\n", "v.raw"), "ElementSpacing"),
        ("nan.mhd", mhd("ElementSpacing = 1 1 nan\n", "v.raw"), "ElementSpacing"),
        ("count.mhd", mhd("ElementSpacing = 1 1\n", "v.raw"), "ElementSpacing has 2 values"),
        (
            "huge.mhd",
            mhd("", "v.raw").replace("DimSize = 4 3 2", "DimSize = 4294967296 2 2"),
            "too large",
        ),
        ("type.mhd", mhd("", "v.raw").replace("MET_SHORT", "MET_LONG_LONG"), "MET_LONG_LONG"),
        (
            "dims.mhd",
            mhd("", "v.raw").replace("DimSize = 4 3 2", "DimSize = 4 3"),
            "DimSize has 2 values",
        ),
        ("list.mhd", mhd("", "LIST"), "one file per slice"),
        ("singular.mhd", mhd("TransformMatrix = 1 0 0 1 0 0 0 0 1\n", "v.raw"), "direction"),
        (
            "bomb.mhd",
            mhd("CompressedData = True\n", "bomb.zraw").replace("DimSize = 4 3 2", "DimSize = 30000 30000 8"),
            "inflate",
        ),
        ("junkz.mhd", mhd("CompressedData = True\n", "junk.zraw"), "zlib"),
        ("no-data-file.mhd", "NDims = 3\nDimSize = 4 3 2\n".into(), "ElementDataFile"),
        ("garbage.mhd", "\u{0}\u{1}binary".into(), "header"),
        ("headersize.mhd", mhd("HeaderSize = -7\n", "v.raw"), "HeaderSize"),
    ];
    for (name, text, want) in cases {
        let p = dir.join(name);
        fs::write(&p, text).unwrap();
        let e = match std::panic::catch_unwind(|| load(&p)) {
            Ok(Ok(_)) => panic!("{name}: loaded a bad file"),
            Ok(Err(e)) => e,
            Err(_) => panic!("{name}: panicked"),
        };
        let msg = e.to_string();
        assert!(msg.contains(want), "{name}: {msg}");
        assert!(
            msg.contains(".mhd") || msg.contains(".raw") || msg.contains(".zraw"),
            "{name}: no file named: {msg}"
        );
        if name == "short.mhd" {
            assert!(matches!(e.kind, ErrorKind::Truncated(_)));
        }
    }
    fs::remove_dir_all(&dir).unwrap();
}

// ------------------------------------------------------------ mutation fuzzing

#[test]
fn mutated_nifti_and_metaimage_files_never_panic() {
    let dir = scratch("mutate");
    let mut nii = nifti_header(&[6, 5, 4], 4, 16, [0.5, 0.5, 2.0]);
    nii.extend(i16_bytes(120));
    let mut mha = mhd(
        "TransformMatrix = 1 0 0 0 1 0 0 0 1\nOffset = 1 2 3\nElementSpacing = 1 1 1\n",
        "LOCAL",
    )
    .replace("DimSize = 4 3 2", "DimSize = 6 5 4")
    .into_bytes();
    mha.extend(i16_bytes(120));
    let mut zmha = mhd("CompressedData = True\n", "LOCAL").into_bytes();
    zmha.extend(zlib(&i16_bytes(24)));
    let sources: [(&str, Vec<u8>); 4] = [("m.nii", nii.clone()), ("m.nii.gz", gzip(&nii)), ("m.mha", mha), ("z.mha", zmha)];
    let mut rng = support::Rng(0xD1B5_4A32_D192_ED03);
    let mut outcomes = [0usize; 2];
    for (name, original) in &sources {
        let p = dir.join(name);
        for round in 0..300 {
            let bytes = support::mutate(original, &mut rng);
            fs::write(&p, &bytes).unwrap();
            match std::panic::catch_unwind(|| load(&p)) {
                Ok(r) => outcomes[r.is_ok() as usize] += 1,
                Err(_) => {
                    let keep = std::env::temp_dir().join(format!("brickcast-panic-{round}-{name}"));
                    fs::write(&keep, &bytes).unwrap();
                    panic!("panicked on a mutation of {name} (round {round}), kept as {}", keep.display());
                }
            }
        }
    }
    eprintln!(
        "mutated NIfTI/MetaImage files: {} loaded, {} clean errors",
        outcomes[1], outcomes[0]
    );
    fs::remove_dir_all(&dir).unwrap();
}

/// Regression (fuzz/corpus/nifti/crash-negative-slope-value-range): a
/// negative `scl_slope` gives a mapping with a negative scale, and
/// `Volume::value_range` returned (largest, smallest).
#[test]
fn negative_scl_slope_gives_an_ordered_value_range() {
    let dir = scratch("nifti-negative-slope");
    let mut file = nifti_header(&[4, 3, 2], 4, 16, [1.0, 1.0, 1.0]);
    file[112..116].copy_from_slice(&(-0.5f32).to_le_bytes());
    file.extend(i16_bytes(24));
    fs::write(dir.join("n.nii"), &file).unwrap();
    let v = load(&dir.join("n.nii")).unwrap().volume;
    assert_eq!(v.value(1, 0, 0), (-1000.0 + 1.0) * -0.5);
    // Raw values -1000..-977: values 500 down to 488.5.
    assert_eq!(v.value_range(), (-977.0 * -0.5, -1000.0 * -0.5));
    fs::remove_dir_all(&dir).unwrap();
}

/// Regression (fuzz/corpus/nifti/crash-huge-vox-offset-overflow): a
/// `vox_offset` of 2⁶⁴ or more (7e22 here) saturates to `u64::MAX`, and
/// adding the data length to it overflowed (a panic with overflow checks).
#[test]
fn huge_vox_offset_is_a_truncation_error() {
    let dir = scratch("nifti-huge-vox-offset");
    let mut file = nifti_header(&[4, 3, 2], 4, 16, [1.0, 1.0, 1.0]);
    file[108..112].copy_from_slice(&7.0e22f32.to_le_bytes());
    file.extend(i16_bytes(24));
    for (name, bytes) in [("o.nii", file.clone()), ("o.nii.gz", gzip(&file))] {
        let p = dir.join(name);
        fs::write(&p, bytes).unwrap();
        let e = load(&p).unwrap_err();
        assert!(matches!(e.kind, ErrorKind::Truncated(_)), "{name}: {e}");
        assert!(e.to_string().contains(name), "{e}");
    }
    fs::remove_dir_all(&dir).unwrap();
}

/// Regression (fuzz/corpus/metaimage/crash-4d-dimsize-overflow, made by hand
/// while writing the fuzz targets): the 4th
/// DimSize is not bounded by the 3-D dims check, and bytes per frame × frames
/// overflowed (a panic with overflow checks).
#[test]
fn huge_fourth_dimsize_is_an_error_not_an_overflow() {
    let dir = scratch("mhd-4d-overflow");
    let header = mhd("", "LOCAL")
        .replace("NDims = 3", "NDims = 4")
        .replace("DimSize = 4 3 2", "DimSize = 4 3 2 18446744073709551615");
    let p = dir.join("f.mha");
    fs::write(&p, [header.as_bytes(), &i16_bytes(24)].concat()).unwrap();
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("f.mha") && e.contains("DimSize"), "{e}");
    fs::remove_dir_all(&dir).unwrap();
}

/// `nifti_header` with an sform (`sform_code`, rows) next to its qform
/// (identity quaternion, offset `qoffset`).
fn with_sform(mut h: Vec<u8>, sform_code: i16, rows: [[f32; 4]; 3], qoffset: [f32; 3]) -> Vec<u8> {
    h[254..256].copy_from_slice(&sform_code.to_le_bytes());
    for (r, row) in rows.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            h[280 + 16 * r + 4 * c..284 + 16 * r + 4 * c].copy_from_slice(&v.to_le_bytes());
        }
    }
    for (i, v) in qoffset.iter().enumerate() {
        h[268 + 4 * i..272 + 4 * i].copy_from_slice(&v.to_le_bytes());
    }
    h
}

#[test]
fn sform_or_qform_follows_itk_or_nibabel() {
    use brickcast_io::NiftiTransform;
    let dir = scratch("nifti-xform");
    // sform: 90° about z, spacing 0.5 0.25 3, origin (10, 20, 30) RAS; the
    // qform: identity rotation at (-1, -2, -3) RAS. They disagree.
    let rows = [[0.0, -0.25, 0.0, 10.0], [0.5, 0.0, 0.0, 20.0], [0.0, 0.0, 3.0, 30.0]];
    let load_as = |name: &str, code: i16, rule| {
        let mut file = with_sform(nifti_header(&[4, 3, 2], 4, 16, [0.5, 0.25, 3.0]), code, rows, [-1.0, -2.0, -3.0]);
        file.extend(i16_bytes(24));
        let p = dir.join(name);
        fs::write(&p, &file).unwrap();
        let opts = LoadOptions {
            nifti_transform: rule,
            ..Default::default()
        };
        let l = brickcast_io::load(&p, &opts).unwrap();
        let note = l.info.notes.iter().find(|n| n.starts_with("geometry from")).unwrap().clone();
        (l.volume.geometry().origin, note)
    };
    // sform_code 2 (aligned): ITK takes the qform, nibabel the sform.
    let (o, note) = load_as("aligned.nii", 2, NiftiTransform::Itk);
    assert_eq!(o, [1.0, 2.0, -3.0]);
    assert!(note.contains("qform") && note.contains("ITK"), "{note}");
    let (o, note) = load_as("aligned.nii", 2, NiftiTransform::Nibabel);
    assert_eq!(o, [-10.0, -20.0, 30.0]);
    assert!(note.contains("sform") && note.contains("nibabel"), "{note}");
    // sform_code 1 (scanner) and a rotation: both take the sform.
    for rule in [NiftiTransform::Itk, NiftiTransform::Nibabel] {
        let (o, note) = load_as("scanner.nii", 1, rule);
        assert_eq!(o, [-10.0, -20.0, 30.0], "{rule:?}");
        assert!(note.starts_with("geometry from the sform"), "{note}");
    }
    // A sheared sform and a qform: ITK falls back to the qform.
    let sheared = [[0.5, 0.2, 0.0, 10.0], [0.0, 0.25, 0.0, 20.0], [0.0, 0.0, 3.0, 30.0]];
    let mut file = with_sform(nifti_header(&[4, 3, 2], 4, 16, [0.5, 0.25, 3.0]), 1, sheared, [-1.0, -2.0, -3.0]);
    file.extend(i16_bytes(24));
    fs::write(dir.join("sheared.nii"), &file).unwrap();
    let l = load(&dir.join("sheared.nii")).unwrap();
    assert_eq!(l.volume.geometry().origin, [1.0, 2.0, -3.0]);
    // ... and with no qform, ITK refuses it, naming the file.
    file[252..254].copy_from_slice(&0i16.to_le_bytes());
    fs::write(dir.join("sheared-only.nii"), &file).unwrap();
    let e = load(&dir.join("sheared-only.nii")).unwrap_err().to_string();
    assert!(e.contains("sheared-only.nii") && e.contains("sheared"), "{e}");
}
