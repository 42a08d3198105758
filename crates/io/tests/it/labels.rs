//! Label maps: Slicer's `.seg.nrrd` (slicerio 1.4.0's, on CTChest4's grid)
//! with its segment names, colours and layers, rendered where the voxels
//! are; plain label volumes; bad label files.

use brickcast_core::labels::{self, LabelMode, LabelTable};
use brickcast_core::render::RenderSettings;
use brickcast_core::{reference, TransferFunction, ValueMapping, Volume};
use brickcast_io::labels::{load_labels, LoadedLabels};
use brickcast_io::{nrrd, LoadOptions};

use crate::formats::sample;

/// Renders label `l` of `layer` two ways and compares the silhouettes:
/// the label renderer, and the reference raycaster on the label's
/// indicator volume (1000 inside, 0 outside) with an opacity step at 500,
/// the same ½-isosurface of the trilinear indicator by an independent path.
fn silhouettes_agree(ct: &Volume, map: &labels::LabelMap, table: &LabelTable, layer: usize, l: u16, az: f64) {
    let s = RenderSettings {
        width: 96,
        height: 96,
        shading: false,
        jitter: false,
        view: brickcast_core::ViewSettings {
            azimuth: az,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut only = table.clone();
    only.apply_json(&format!(r#"{{"*": {{"visible": false}}, "{l}": {{"visible": true}}}}"#))
        .unwrap();
    let tf = TransferFunction::new(vec![(0.0, [1.0; 3]), (1000.0, [1.0; 3])], vec![(0.0, 0.0), (1000.0, 1.0)], 1.0).unwrap();
    let a = labels::render(ct, &tf, &s, map, &only, LabelMode::Alone).unwrap();
    let ind: Vec<u16> = map.layers()[layer].iter().map(|&v| if v == l { 1000 } else { 0 }).collect();
    let iv = Volume::new(map.dims(), ind, ValueMapping::IDENTITY, *map.geometry()).unwrap();
    let step = TransferFunction::new(
        vec![(0.0, [1.0; 3]), (1000.0, [1.0; 3])],
        vec![(0.0, 0.0), (499.0, 0.0), (501.0, 1.0), (1000.0, 1.0)],
        1.0,
    )
    .unwrap();
    let b = reference::render(&iv, &step, &s).unwrap();
    let (mut both, mut either) = (0, 0);
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        both += (p[3] > 0.0 && q[3] > 0.0) as usize;
        either += (p[3] > 0.0 || q[3] > 0.0) as usize;
    }
    let iou = both as f64 / either.max(1) as f64;
    assert!(
        either > 0 && iou > 0.95,
        "label {l} '{}' from azimuth {az}: IoU {iou:.3} over {either} pixels",
        table.get(l).unwrap().name
    );
}

/// CTChest4 and one of slicerio's segmentations of it, when fetched.
fn ct_and_segmentation(seg: &str) -> Option<(Volume, LoadedLabels)> {
    let (ct, seg) = (sample("CTChest4.nrrd")?, sample(&format!("slicer-seg/{seg}"))?);
    Some((nrrd::load(&ct).unwrap().volume, load_labels(&seg, &LoadOptions::default()).unwrap()))
}

#[test]
fn slicer_segmentation_has_its_names_colours_and_grid() {
    let Some((ct, l)) = ct_and_segmentation("Segmentation.seg.nrrd") else {
        return;
    };
    assert_eq!(l.format, "seg.nrrd");
    assert_eq!(l.map.dims(), ct.dims());
    assert_eq!(l.map.geometry(), ct.geometry());
    assert_eq!(l.map.layers().len(), 1);
    assert_eq!(l.table.len(), 7);
    let lung = l.table.get(5).unwrap();
    assert_eq!((lung.name.as_str(), lung.color), ("right lung", [0.0862745, 0.772549, 0.278431]));
    assert_eq!(l.table.get(1).unwrap().name, "ribs");
    let counts = l.map.counts();
    assert_eq!(
        counts.keys().copied().collect::<Vec<_>>(),
        (1..=7).collect::<Vec<_>>(),
        "every segment has voxels"
    );
    for v in [1, 5, 6] {
        silhouettes_agree(&ct, &l.map, &l.table, 0, v, 0.0);
        silhouettes_agree(&ct, &l.map, &l.table, 0, v, 70.0);
    }
}

#[test]
fn overlapping_segments_keep_both_layers() {
    let Some((ct, l)) = ct_and_segmentation("SegmentationOverlapping.seg.nrrd") else {
        return;
    };
    assert_eq!(l.map.layers().len(), 2);
    assert_eq!(l.table.len(), 8);
    let sphere = l.table.get(8).unwrap();
    assert_eq!(
        (sphere.name.as_str(), sphere.color),
        ("overlapping sphere", [0.862745, 0.960784, 0.0784314])
    );
    let [a, b] = [&l.map.layers()[0], &l.map.layers()[1]];
    let overlap = a.iter().zip(b).filter(|(x, y)| **x != 0 && **y == 8).count();
    assert!(overlap > 100, "the sphere overlaps other segments in {overlap} voxels");
    assert!(b.iter().all(|&v| v == 0 || v == 8));
    // Layer 0 is the plain segmentation's labels, renumbered from 1 as its segments are.
    let plain = sample("slicer-seg/Segmentation.seg.nrrd").map(|p| load_labels(&p, &LoadOptions::default()).unwrap());
    if let Some(plain) = plain {
        assert_eq!(plain.map.layers()[0], *a);
    }
    silhouettes_agree(&ct, &l.map, &l.table, 1, 8, 30.0);
    // Both layers show: the sphere in front of the ribs, and the ribs.
    let s = RenderSettings {
        width: 96,
        height: 96,
        shading: false,
        ..Default::default()
    };
    let tf = TransferFunction::new(vec![(0.0, [1.0; 3])], vec![(0.0, 0.0)], 1.0).unwrap();
    // The tissue segment encloses the others: show only the two.
    let mut two = l.table.clone();
    two.apply_json(r#"{"*": {"visible": false}, "1": {"visible": true}, "8": {"visible": true}}"#)
        .unwrap();
    let img = labels::render(&ct, &tf, &s, &l.map, &two, LabelMode::Alone).unwrap();
    for v in [1, 8] {
        let c = l.table.get(v).unwrap().color;
        let shown = img.pixels.iter().filter(|p| (0..3).all(|k| (p[k] - c[k]).abs() < 1e-5)).count();
        assert!(shown > 10, "label {v} shows in {shown} pixels");
    }
}

#[test]
fn bad_label_files_are_clear_errors() {
    let dir = std::env::temp_dir().join(format!("brickcast-labels-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let head = |extra: &str, data: &[u8], dims: &str| {
        let mut f = format!("NRRD0004\ntype: uint8\ndimension: 3\nsizes: {dims}\nencoding: raw\n{extra}\n").into_bytes();
        f.extend_from_slice(data);
        f
    };
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "float.nrrd",
            {
                let mut f = b"NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 2\nencoding: raw\nendian: little\n\n".to_vec();
                for x in [0.5f32, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0] {
                    f.extend(x.to_le_bytes());
                }
                f
            },
            "is not a label: labels are whole numbers",
        ),
        (
            "unclaimed.seg.nrrd",
            head(
                "Segment0_Name:=a\nSegment0_LabelValue:=1\nSegment0_Layer:=0\n",
                &[0, 1, 2, 0, 0, 0, 0, 0],
                "2 2 2",
            ),
            "hold value 2, which no segment",
        ),
        (
            "layer.seg.nrrd",
            head(
                "Segment0_Name:=a\nSegment0_LabelValue:=1\nSegment0_Layer:=3\n",
                &[0, 1, 0, 0, 0, 0, 0, 0],
                "2 2 2",
            ),
            "in layer 3, but the file has 1 layer",
        ),
        (
            "color.seg.nrrd",
            head("Segment0_Color:=1 0\nSegment0_LabelValue:=1\n", &[0, 1, 0, 0, 0, 0, 0, 0], "2 2 2"),
            "Segment0_Color '1 0'",
        ),
        (
            "value.seg.nrrd",
            head("Segment0_LabelValue:=0\n", &[0; 8], "2 2 2"),
            "Segment0_LabelValue '0'",
        ),
    ];
    for (name, bytes, want) in cases {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        let e = load_labels(&p, &LoadOptions::default()).unwrap_err().to_string();
        assert!(e.contains(name) && e.contains(want), "{name}: {e}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
