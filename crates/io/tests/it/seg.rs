//! DICOM SEG as label maps: BINARY with overlapping, sparse segments on an
//! oblique grid, LABELMAP, and SEGs that lie.

use std::path::{Path, PathBuf};

use brickcast_core::math::Point3;
use brickcast_io::labels::load_labels;
use brickcast_io::{ErrorKind, LoadOptions};
use dicom_core::value::DataSetSequence;
use dicom_core::{DataElement, PrimitiveValue, Tag, VR};
use dicom_dictionary_std::tags;
use dicom_object::{FileMetaTableBuilder, InMemDicomObject};

const SEG: &str = "1.2.840.10008.5.1.4.1.1.66.4";

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("brickcast-seg-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn el(tag: Tag, vr: VR, v: impl Into<PrimitiveValue>) -> DataElement<InMemDicomObject> {
    DataElement::new(tag, vr, v.into())
}

fn seq(tag: Tag, items: Vec<InMemDicomObject>) -> DataElement<InMemDicomObject> {
    DataElement::new(tag, VR::SQ, DataSetSequence::from(items))
}

fn item(elements: Vec<DataElement<InMemDicomObject>>) -> InMemDicomObject {
    InMemDicomObject::from_element_iter(elements)
}

fn ds(v: &[f64]) -> String {
    v.iter().map(|x| format!("{x}")).collect::<Vec<_>>().join("\\")
}

/// What a test SEG holds.
struct Spec {
    ty: &'static str,
    bits: u16,
    rows: u16,
    cols: u16,
    /// Row and column directions (ImageOrientationPatient).
    iop: [f64; 6],
    /// Pixel spacing (row spacing, column spacing), as DICOM orders it.
    ps: [f64; 2],
    /// Segments: (number, label, CIELab).
    segments: Vec<(u16, &'static str, [u16; 3])>,
    /// Frames: (segment, position, pixels row-major).
    frames: Vec<(u16, [f64; 3], Vec<u16>)>,
}

fn write(path: &Path, s: &Spec) {
    let mut obj = InMemDicomObject::new_empty();
    for e in [
        el(tags::SOP_CLASS_UID, VR::UI, SEG),
        el(tags::SOP_INSTANCE_UID, VR::UI, "1.2.3.9.1"),
        el(tags::SERIES_INSTANCE_UID, VR::UI, "1.2.3.9"),
        el(tags::MODALITY, VR::CS, "SEG"),
        el(tags::SEGMENTATION_TYPE, VR::CS, s.ty),
        el(tags::SAMPLES_PER_PIXEL, VR::US, 1u16),
        el(tags::PHOTOMETRIC_INTERPRETATION, VR::CS, "MONOCHROME2"),
        el(tags::NUMBER_OF_FRAMES, VR::IS, s.frames.len().to_string()),
        el(tags::ROWS, VR::US, s.rows),
        el(tags::COLUMNS, VR::US, s.cols),
        el(tags::BITS_ALLOCATED, VR::US, s.bits),
        el(tags::BITS_STORED, VR::US, s.bits),
        el(tags::HIGH_BIT, VR::US, s.bits - 1),
        el(tags::PIXEL_REPRESENTATION, VR::US, 0u16),
    ] {
        obj.put(e);
    }
    obj.put(seq(
        tags::SEGMENT_SEQUENCE,
        s.segments
            .iter()
            .map(|(n, name, lab)| {
                item(vec![
                    el(tags::SEGMENT_NUMBER, VR::US, *n),
                    el(tags::SEGMENT_LABEL, VR::LO, *name),
                    el(
                        tags::RECOMMENDED_DISPLAY_CIE_LAB_VALUE,
                        VR::US,
                        PrimitiveValue::U16(lab.to_vec().into()),
                    ),
                ])
            })
            .collect(),
    ));
    obj.put(seq(
        tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE,
        vec![item(vec![
            seq(
                tags::PLANE_ORIENTATION_SEQUENCE,
                vec![item(vec![el(tags::IMAGE_ORIENTATION_PATIENT, VR::DS, ds(&s.iop))])],
            ),
            seq(
                tags::PIXEL_MEASURES_SEQUENCE,
                vec![item(vec![el(tags::PIXEL_SPACING, VR::DS, ds(&s.ps))])],
            ),
        ])],
    ));
    obj.put(seq(
        tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE,
        s.frames
            .iter()
            .map(|(seg, pos, _)| {
                item(vec![
                    seq(
                        tags::SEGMENT_IDENTIFICATION_SEQUENCE,
                        vec![item(vec![el(tags::REFERENCED_SEGMENT_NUMBER, VR::US, *seg)])],
                    ),
                    seq(
                        tags::PLANE_POSITION_SEQUENCE,
                        vec![item(vec![el(tags::IMAGE_POSITION_PATIENT, VR::DS, ds(pos))])],
                    ),
                ])
            })
            .collect(),
    ));
    let values: Vec<u16> = s.frames.iter().flat_map(|f| f.2.iter().copied()).collect();
    let bytes: Vec<u8> = match s.bits {
        1 => {
            let mut b = vec![0u8; values.len().div_ceil(8)];
            for (i, &v) in values.iter().enumerate() {
                b[i / 8] |= ((v != 0) as u8) << (i % 8);
            }
            b
        }
        8 => values.iter().map(|&v| v as u8).collect(),
        _ => values.iter().flat_map(|v| v.to_le_bytes()).collect(),
    };
    obj.put(el(tags::PIXEL_DATA, VR::OB, PrimitiveValue::U8(bytes.into())));
    let meta = FileMetaTableBuilder::new()
        .transfer_syntax("1.2.840.10008.1.2.1")
        .media_storage_sop_class_uid(SEG)
        .media_storage_sop_instance_uid("1.2.3.9.1");
    obj.with_meta(meta).unwrap().write_to_file(path).unwrap();
}

/// An oblique BINARY SEG: segment 1 on planes 0-2, segment 2 on planes 2
/// and 4 (plane 3 has no frame), overlapping segment 1 on plane 2.
fn oblique() -> Spec {
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    let (rows, cols) = (4u16, 5u16);
    let normal = [0.0, -s, c];
    let base = [10.0, -20.0, 30.0];
    let at = |k: f64| {
        [
            base[0] + 2.5 * k * normal[0],
            base[1] + 2.5 * k * normal[1],
            base[2] + 2.5 * k * normal[2],
        ]
    };
    let mask = |f: &dyn Fn(usize, usize) -> bool| -> Vec<u16> {
        (0..rows as usize)
            .flat_map(|r| (0..cols as usize).map(move |c| (r, c)))
            .map(|(r, c)| f(r, c) as u16)
            .collect()
    };
    Spec {
        ty: "BINARY",
        bits: 1,
        rows,
        cols,
        iop: [1.0, 0.0, 0.0, 0.0, c, s],
        ps: [0.8, 0.6],
        segments: vec![(1, "liver", [35000, 50000, 45000]), (2, "tumour", [20000, 30000, 50000])],
        frames: vec![
            (1, at(0.0), mask(&|r, _| r < 2)),
            (1, at(1.0), mask(&|r, c| r < 2 && c < 3)),
            (1, at(2.0), mask(&|_, c| c == 0)),
            (2, at(2.0), mask(&|r, c| r == 0 && c < 2)),
            (2, at(4.0), mask(&|r, c| r == 3 && c == 4)),
        ],
    }
}

#[test]
fn a_binary_seg_with_overlapping_sparse_segments_is_two_layers_on_its_grid() {
    let dir = scratch("binary");
    let p = dir.join("seg.dcm");
    let spec = oblique();
    write(&p, &spec);
    let l = load_labels(&p, &LoadOptions::default()).unwrap();
    assert_eq!(l.format, "DICOM SEG");
    assert_eq!(l.map.dims(), [5, 4, 5], "columns, rows, planes 0..=4");
    assert_eq!(l.map.layers().len(), 2, "segment 2 overlaps segment 1 on plane 2");
    let g = l.map.geometry();
    assert_eq!(g.spacing, [0.6, 0.8, 2.5]);
    assert_eq!(g.origin, [10.0, -20.0, 30.0]);
    // Voxel (i, j, k) lands at origin + i·0.6·row + j·0.8·col + k·2.5·normal.
    let w = g.world_from_voxel().apply_point(Point3::new(4.0, 3.0, 4.0));
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    let want = [
        10.0 + 4.0 * 0.6,
        -20.0 + 3.0 * 0.8 * c - 4.0 * 2.5 * s,
        30.0 + 3.0 * 0.8 * s + 4.0 * 2.5 * c,
    ];
    for a in 0..3 {
        assert!((w.to_array()[a] - want[a]).abs() < 1e-9, "{w:?} vs {want:?}");
    }
    let at = |i: i64, j: i64, k: i64| [0, 1].map(|layer| l.map.get(layer, i, j, k));
    assert_eq!(at(0, 0, 0), [1, 0]);
    assert_eq!(at(4, 1, 0), [1, 0]);
    assert_eq!(at(4, 2, 0), [0, 0]);
    assert_eq!(at(3, 0, 1), [0, 0]);
    assert_eq!(at(0, 0, 2), [1, 2], "the overlap keeps both segments");
    assert_eq!(at(1, 0, 2), [0, 2]);
    assert_eq!(at(0, 0, 3), [0, 0], "no frame: empty plane");
    assert_eq!(at(4, 3, 4), [0, 2]);
    let counts = l.map.counts();
    assert_eq!((counts[&1], counts[&2]), (10 + 6 + 4, 2 + 1));
    let liver = l.table.get(1).unwrap();
    assert_eq!(liver.name, "liver");
    let tumour = l.table.get(2).unwrap();
    assert_eq!(tumour.name, "tumour");
    assert_ne!(liver.color, tumour.color);
    assert!(liver.color.iter().chain(&tumour.color).all(|c| (0.0..=1.0).contains(c)));
}

#[test]
fn a_labelmap_seg_is_one_layer_of_segment_numbers() {
    let dir = scratch("labelmap");
    let p = dir.join("seg.dcm");
    let frame = |v: u16| {
        (
            0,
            [0.0, 0.0, 2.0 * v as f64],
            (0..6u16).map(|i| if i % 2 == 0 { 300 + v } else { 0 }).collect(),
        )
    };
    let spec = Spec {
        ty: "LABELMAP",
        bits: 16,
        rows: 2,
        cols: 3,
        iop: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        ps: [1.0, 1.0],
        segments: vec![(300, "a", [30000, 30000, 30000]), (301, "b", [40000, 30000, 30000])],
        frames: vec![frame(0), frame(1)],
    };
    write(&p, &spec);
    let l = load_labels(&p, &LoadOptions::default()).unwrap();
    assert_eq!((l.map.dims(), l.map.layers().len()), ([3, 2, 2], 1));
    assert_eq!([l.map.get(0, 0, 0, 0), l.map.get(0, 1, 0, 0), l.map.get(0, 1, 1, 1)], [300, 0, 301]);
    assert_eq!(l.map.geometry().spacing, [1.0, 1.0, 2.0]);
}

#[test]
fn lying_segs_are_clear_errors() {
    let dir = scratch("bad");
    type Edit = Box<dyn Fn(&mut Spec)>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "off-grid",
            Box::new(|s: &mut Spec| s.frames[1].1[0] += 0.3),
            "frame 2 is not on the grid",
        ),
        (
            "missing-segment",
            Box::new(|s: &mut Spec| s.frames[0].0 = 7),
            "references segment 7",
        ),
        (
            "far-apart",
            Box::new(|s: &mut Spec| {
                let n = [0.0, -(30f64.to_radians().sin()), 30f64.to_radians().cos()];
                s.frames[4].1 = [10.0 + 1e7 * n[0], -20.0 + 1e7 * n[1], 30.0 + 1e7 * n[2]];
            }),
            "more than the file's 5 frames can fill",
        ),
        ("bad-type", Box::new(|s: &mut Spec| s.ty = "SURFACE"), "SegmentationType 'SURFACE'"),
        ("no-orientation", Box::new(|s: &mut Spec| s.iop = [0.0; 6]), "not two unit vectors"),
    ];
    for (name, edit, want) in cases {
        let p = dir.join(format!("{name}.dcm"));
        let mut spec = oblique();
        edit(&mut spec);
        write(&p, &spec);
        let e = load_labels(&p, &LoadOptions::default()).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains(&format!("{name}.dcm")) && msg.contains(want), "{name}: {msg}");
    }
    // Pixel data cut short: the file says 5 frames of 20 bits.
    let p = dir.join("short.dcm");
    let mut spec = oblique();
    spec.frames.push((1, [10.0, -20.0, 30.0], vec![]));
    write(&p, &spec);
    let e = load_labels(&p, &LoadOptions::default()).unwrap_err();
    assert!(
        matches!(e.kind, ErrorKind::Truncated(_)) || e.to_string().contains("PixelData"),
        "{e}"
    );
}
