//! NIfTI-2: files written by nibabel 5.4.2 (`scripts/make-nifti2-data.py`,
//! run here when `data/nifti2/` is missing; it makes its own venv) must load
//! to nibabel's values and affine (RAS → LPS); the LIDC CT as NIfTI-2 must
//! load exactly as the NIfTI-1 copy does; hand-made bad NIfTI-2 headers are
//! clean errors naming the file. Without network for the venv the nibabel
//! tests print a note and pass; the bad-input tests need no data.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use brickcast_io::{ErrorKind, LoadOptions, Loaded, NiftiTransform};

fn load(p: &Path) -> Result<Loaded, brickcast_io::Error> {
    brickcast_io::load(p, &LoadOptions::default())
}

fn load_frame(p: &Path, frame: usize) -> Result<Loaded, brickcast_io::Error> {
    load_frame_by(p, frame, NiftiTransform::default())
}

fn load_frame_by(p: &Path, frame: usize, rule: NiftiTransform) -> Result<Loaded, brickcast_io::Error> {
    brickcast_io::load(
        p,
        &LoadOptions {
            frame: Some(frame),
            nifti_transform: rule,
            ..Default::default()
        },
    )
}

/// `data/nifti2`, generating it with nibabel if needed.
fn nifti2_data() -> Option<PathBuf> {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data");
    let out = data.join("nifti2");
    static GENERATE: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _one_at_a_time = GENERATE.lock().unwrap_or_else(|e| e.into_inner());
    if !out.join(".complete").exists() {
        let _ = fs::create_dir_all(&data);
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/make-nifti2-data.py");
        let ok = std::process::Command::new("python3")
            .arg(&script)
            .arg(&data)
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        if !ok || !out.join(".complete").exists() {
            eprintln!("note: could not make data/nifti2 (nibabel unavailable: no network?), test skipped");
            return None;
        }
    }
    Some(out)
}

/// A number list from the flat JSON the script writes (no serde_json dependency).
fn json_list(text: &str, key: &str) -> Vec<f64> {
    let start = text.find(&format!("\"{key}\"")).unwrap_or_else(|| panic!("no {key}"));
    let rest = &text[start..];
    let (a, b) = (rest.find('[').unwrap(), rest.find(']').unwrap());
    rest[a + 1..b]
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| s.trim().parse().unwrap())
        .collect()
}

fn json_number(text: &str, key: &str) -> f64 {
    let start = text.find(&format!("\"{key}\":")).unwrap_or_else(|| panic!("no {key}")) + key.len() + 3;
    let rest = text[start..].trim_start();
    let end = rest.find([',', '}']).unwrap();
    rest[..end].trim().parse().unwrap()
}

#[test]
fn nibabel_nifti2_files_load_to_nibabels_values_and_affine() {
    let Some(x) = nifti2_data() else { return };
    for (file, json) in [
        ("int16_scl.nii", "int16_scl"),
        ("float32.nii", "float32"),
        ("oblique.nii", "oblique"),
        ("qform.nii", "qform"),
        ("gz.nii.gz", "gz"),
        ("pair.hdr", "pair"),
        ("pair.img", "pair"),
        ("four_d.nii", "four_d"),
    ] {
        let text = fs::read_to_string(x.join(format!("{json}.json"))).unwrap();
        let shape = json_list(&text, "shape");
        let frame = json_number(&text, "frame") as usize;
        // nibabel's rule: the sform as it is (ITK's differs below).
        let l = load_frame_by(&x.join(file), frame, NiftiTransform::Nibabel).unwrap_or_else(|e| panic!("{file}: {e}"));
        let v = &l.volume;
        let dims = v.dims();
        assert_eq!(dims.map(|d| d as f64), [shape[0], shape[1], shape[2]], "{file}");
        assert!(l.info.notes.iter().any(|n| n.contains("NIfTI-2")), "{file}: {:?}", l.info.notes);
        // Values: exactly what nibabel's get_fdata says (HU for int16_scl).
        let values = json_list(&text, "values");
        assert_eq!(values.len(), dims[0] * dims[1] * dims[2], "{file}");
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    let want = values[i + dims[0] * (j + dims[1] * k)];
                    assert_eq!(v.value(i, j, k), want, "{file} at ({i}, {j}, {k})");
                }
            }
        }
        // Geometry: nibabel's RAS affine with x and y negated (LPS), at every corner.
        let a = json_list(&text, "affine");
        let lps = |r: usize, c: usize| if r < 2 { -a[4 * r + c] } else { a[4 * r + c] };
        for c in 0..8 {
            let ijk = [0, 1, 2].map(|ax| if c >> ax & 1 == 1 { (dims[ax] - 1) as f64 } else { 0.0 });
            let want = [0, 1, 2].map(|r| lps(r, 0) * ijk[0] + lps(r, 1) * ijk[1] + lps(r, 2) * ijk[2] + lps(r, 3));
            let p = v.world_from_index(ijk);
            let d = [p.x - want[0], p.y - want[1], p.z - want[2]];
            assert!(
                d.iter().all(|e| e.abs() < 1e-9),
                "{file}: corner {ijk:?} at {p:?}, nibabel {want:?}"
            );
        }
        let g = v.geometry();
        for ax in 0..3 {
            let len = (0..3).map(|r| a[4 * r + ax].powi(2)).sum::<f64>().sqrt();
            assert!((g.spacing[ax] - len).abs() < 1e-12, "{file}: spacing {:?}", g.spacing);
        }
        let method = if json_number(&text, "sform_code") > 0.0 { "sform" } else { "qform" };
        assert!(l.info.notes.iter().any(|n| n.contains(method)), "{file}: {:?}", l.info.notes);
        assert!(l.info.has_patient_orientation, "{file}");
    }
    // ITK's rule (the default) on int16_scl.nii, whose header nibabel wrote
    // with an sform of 0.8 x 0.8 x 1.25 mm voxels and pixdim left at 1: ITK
    // takes the sform's direction and origin but spacing from pixdim
    // (itkNiftiImageIO.cxx, ReadImageInformation: SetSpacing(dx, dy, dz)).
    let itk = load_frame(&x.join("int16_scl.nii"), 0).unwrap().volume;
    let g = itk.geometry();
    assert_eq!(g.spacing, [1.0; 3]);
    let p = itk.world_from_index([4.0, 0.0, 0.0]);
    assert!(
        (p.x - 96.0).abs() < 1e-9 && (p.y - 120.0).abs() < 1e-9 && (p.z - 50.0).abs() < 1e-9,
        "{p:?}"
    );
    // The other frames of the 4D file, and one past the end.
    let four = x.join("four_d.nii");
    for t in 0..3 {
        let v = load_frame(&four, t).unwrap().volume;
        assert_eq!(v.value(1, 0, 0), 1.0 + 100.0 * t as f64);
    }
    let e = load_frame(&four, 3).unwrap_err().to_string();
    assert!(e.contains("3 volume(s)") && e.contains("four_d.nii"), "{e}");
}

#[test]
fn lidc_as_nifti2_loads_like_nifti1() {
    let Some(x) = nifti2_data() else { return };
    let (n1, n2) = (x.join("../crossformat/lidc.nii"), x.join("lidc2.nii"));
    if !n1.exists() || !n2.exists() {
        eprintln!("note: data/crossformat/lidc.nii or data/nifti2/lidc2.nii absent, test skipped");
        return;
    }
    let (a, b) = (load(&n1).unwrap(), load(&n2).unwrap());
    assert_eq!(a.volume.dims(), b.volume.dims());
    assert_eq!(a.volume.mapping(), b.volume.mapping());
    assert!(a.volume.data() == b.volume.data(), "voxels differ");
    let d = a.volume.dims();
    for c in 0..8 {
        let ijk = [0, 1, 2].map(|ax| if c >> ax & 1 == 1 { (d[ax] - 1) as f64 } else { 0.0 });
        let (p, q) = (a.volume.world_from_index(ijk), b.volume.world_from_index(ijk));
        let far = ((p.x - q.x).powi(2) + (p.y - q.y).powi(2) + (p.z - q.z).powi(2)).sqrt();
        // NIfTI-1 stores the affine in f32, NIfTI-2 in f64.
        assert!(far < 1e-4, "corner {ijk:?}: {p:?} vs {q:?}");
    }
}

// ------------------------------------------------------------ hand-made

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("brickcast-nifti2-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

/// A little-endian single-file NIfTI-2 header (+ 4-byte extension flag):
/// `pixdim` geometry (no sform, no qform), voxels at 544.
fn n2_header(dims: &[i64], datatype: i16, bitpix: i16, pixdim: [f64; 3]) -> Vec<u8> {
    let mut h = vec![0u8; 544];
    h[0..4].copy_from_slice(&540i32.to_le_bytes());
    h[4..12].copy_from_slice(b"n+2\0\r\n\x1a\n");
    h[12..14].copy_from_slice(&datatype.to_le_bytes());
    h[14..16].copy_from_slice(&bitpix.to_le_bytes());
    let mut dim = [1i64; 8];
    dim[0] = dims.len() as i64;
    dim[1..=dims.len()].copy_from_slice(dims);
    for (i, d) in dim.iter().enumerate() {
        h[16 + 8 * i..24 + 8 * i].copy_from_slice(&d.to_le_bytes());
    }
    let pd = [1.0, pixdim[0], pixdim[1], pixdim[2], 1.0, 1.0, 1.0, 1.0];
    for (i, p) in pd.iter().enumerate() {
        h[104 + 8 * i..112 + 8 * i].copy_from_slice(&p.to_le_bytes());
    }
    h[168..176].copy_from_slice(&544i64.to_le_bytes());
    h
}

fn i16_bytes(n: usize) -> Vec<u8> {
    (0..n).flat_map(|v| (v as i16 - 1000).to_le_bytes()).collect()
}

/// The same header and voxels in big-endian byte order.
fn to_big_endian(le: &[u8]) -> Vec<u8> {
    let mut b = le.to_vec();
    let mut swap = |at: usize, n: usize| b[at..at + n].reverse();
    swap(0, 4);
    swap(12, 2);
    swap(14, 2);
    for i in 0..8 {
        swap(16 + 8 * i, 8);
        swap(104 + 8 * i, 8);
    }
    swap(168, 8);
    for at in (544..le.len()).step_by(2) {
        swap(at, 2);
    }
    b
}

#[test]
fn hand_made_nifti2_loads_in_both_byte_orders() {
    let dir = scratch("ok");
    let mut f = n2_header(&[4, 3, 2], 4, 16, [0.5, 0.75, 2.0]);
    f.extend(i16_bytes(24));
    for (name, bytes) in [
        ("le.nii", f.clone()),
        ("be.nii", to_big_endian(&f)),
        ("le.nii.gz", gzip(&f)),
        ("be.nii.gz", gzip(&to_big_endian(&f))),
    ] {
        let p = dir.join(name);
        fs::write(&p, bytes).unwrap();
        let l = load(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
        let v = &l.volume;
        assert_eq!(v.dims(), [4, 3, 2], "{name}");
        assert_eq!(v.value(0, 0, 0), -1000.0, "{name}");
        assert_eq!(v.value(3, 2, 1), -977.0, "{name}");
        assert_eq!(v.geometry().spacing, [0.5, 0.75, 2.0], "{name}");
        assert_eq!(l.info.dtype, "int16");
        assert!(!l.info.has_patient_orientation, "{name}: pixdim only");
    }
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_nifti2_files_are_clear_errors() {
    let dir = scratch("bad");
    let good = {
        let mut f = n2_header(&[4, 3, 2], 4, 16, [1.0, 1.0, 1.0]);
        f.extend(i16_bytes(24));
        f
    };
    let patch = |at: usize, bytes: &[u8]| {
        let mut f = good.clone();
        f[at..at + bytes.len()].copy_from_slice(bytes);
        f
    };
    let mut huge = n2_header(&[1 << 40, 2, 2], 4, 16, [1.0, 1.0, 1.0]);
    huge.extend(i16_bytes(100));
    // Promises 2 GiB; ~2 KB of gzip cannot hold that.
    let mut bomb = n2_header(&[1024, 1024, 1024], 4, 16, [1.0, 1.0, 1.0]);
    bomb.extend(vec![0u8; 1 << 20]);
    let mut five_d = n2_header(&[4, 3, 1, 1, 2], 4, 16, [1.0, 1.0, 1.0]);
    five_d.extend(i16_bytes(24));
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("short-header.nii", good[..300].to_vec(), "540 bytes"),
        ("short-header.nii.gz", gzip(&good[..300]), "540 bytes"),
        ("truncated.nii", good[..good.len() - 10].to_vec(), "need"),
        ("dims-2-40.nii", huge, "too large"),
        ("negative-dim.nii", patch(32, &(-3i64).to_le_bytes()), "dim[2] = -3"),
        ("dim0.nii", patch(16, &9i64.to_le_bytes()), "dim[0] = 9"),
        ("five-d.nii", five_d, "5-D"),
        ("vox-offset-past-end.nii", patch(168, &(1i64 << 40).to_le_bytes()), "past the end"),
        ("vox-offset-max.nii", patch(168, &i64::MAX.to_le_bytes()), "past the end"),
        (
            "vox-offset-max.nii.gz",
            gzip(&patch(168, &i64::MAX.to_le_bytes())),
            "compressed bytes can hold",
        ),
        ("vox-offset-small.nii", patch(168, &348i64.to_le_bytes()), "vox_offset 348"),
        ("vox-offset-negative.nii", patch(168, &(-1i64).to_le_bytes()), "vox_offset -1"),
        ("bad-datatype.nii", patch(12, &99i16.to_le_bytes()), "unknown datatype code 99"),
        ("rgb.nii", patch(12, &128i16.to_le_bytes()), "RGB"),
        ("bitpix.nii", patch(14, &8i16.to_le_bytes()), "bitpix"),
        ("nan-pixdim.nii", patch(112, &f64::NAN.to_le_bytes()), "pixdim[1]"),
        ("inf-pixdim.nii", patch(120, &f64::INFINITY.to_le_bytes()), "pixdim[2]"),
        (
            "nan-srow.nii",
            {
                let mut f = patch(348, &1i32.to_le_bytes());
                f[400..408].copy_from_slice(&f64::NAN.to_le_bytes());
                f
            },
            "sform",
        ),
        ("bad-magic.nii", patch(4, b"n+1\0\0\0\0\0"), "magic"),
        ("bomb.nii.gz", gzip(&bomb), "compressed bytes can hold"),
        ("not-gzip.nii.gz", [&[0x1f, 0x8b][..], &good[2..]].concat(), "gzip"),
    ];
    crate::support::assert_clear_errors(&dir, cases);
    // A header that promises 32 MiB, in a gzip that really inflates to 64 MiB:
    // only the promised bytes are read.
    let mut tail = n2_header(&[512, 512, 64], 4, 16, [1.0, 1.0, 1.0]);
    tail.extend(vec![0u8; 64 << 20]);
    fs::write(dir.join("tail.nii.gz"), gzip(&tail)).unwrap();
    let l = load(&dir.join("tail.nii.gz")).unwrap();
    assert_eq!(l.volume.dims(), [512, 512, 64]);
    // One that inflates to less than it promises is truncated.
    let short = n2_header(&[512, 512, 64], 4, 16, [1.0, 1.0, 1.0]);
    let p = dir.join("short.nii.gz");
    fs::write(&p, gzip(&[short, vec![0u8; 1 << 20]].concat())).unwrap();
    let e = load(&p).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::Truncated(_)), "{e}");
    assert!(e.to_string().contains("short.nii.gz"), "{e}");
    // A .hdr/.img pair whose .img is missing names the .img.
    let mut hdr = good[..540].to_vec();
    hdr[4..12].copy_from_slice(b"ni2\0\r\n\x1a\n");
    hdr[168..176].copy_from_slice(&0i64.to_le_bytes());
    fs::write(dir.join("lone.hdr"), &hdr).unwrap();
    let e = load(&dir.join("lone.hdr")).unwrap_err().to_string();
    assert!(e.contains("lone.img"), "{e}");
    fs::write(dir.join("lone.img"), i16_bytes(24)).unwrap();
    let l = load(&dir.join("lone.hdr")).unwrap();
    assert_eq!(l.volume.value(1, 0, 0), -999.0);
    fs::remove_dir_all(&dir).unwrap();
}
