//! OME-Zarr: round trips through the writer, stores written with zarrs in
//! other shapes, and bad stores (each a typed error, never a panic).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use brickcast_core::math::{Mat3, Vec3};
use brickcast_core::phantom::phantom;
use brickcast_core::{Geometry, ValueMapping, Volume};
use serde_json::json;
use zarrs::array::codec::{GzipCodec, ZstdCodec};
use zarrs::array::{data_type, ArrayBuilder, FillValueMetadata};
use zarrs::filesystem::FilesystemStore;
use zarrs::group::GroupBuilder;

use super::write::{write, WriteOptions};
use super::{is_store, load};
use crate::error::ErrorKind;
use crate::sample::DType;

fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir()
        .join(format!("brickcast-zarr-{}", std::process::id()))
        .join(test);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn rotated() -> Geometry {
    let (c, s) = (0.8f64, 0.6f64);
    Geometry {
        spacing: [0.7, 0.8, 1.25],
        origin: [-120.5, 33.0, 7.25],
        direction: Mat3::from_cols(Vec3::new(c, s, 0.0), Vec3::new(-s, c, 0.0), Vec3::new(0.0, 0.0, 1.0)),
    }
}

fn assert_same(got: &Volume, want: &Volume) {
    assert_eq!(got.dims(), want.dims());
    assert_eq!(got.mapping(), want.mapping());
    assert_eq!(got.geometry(), want.geometry());
    assert!(got.data() == want.data(), "voxels differ");
}

#[test]
fn phantom_round_trips_through_convert_with_geometry_and_pyramid() {
    let d = scratch("roundtrip");
    let mut v = phantom([70, 50, 37]).unwrap();
    v.set_geometry(rotated()).unwrap();
    assert_eq!(v.mapping(), ValueMapping::SIGNED16);
    let out = d.join("p.ome.zarr");
    let calls = std::sync::atomic::AtomicU64::new(0);
    let opts = WriteOptions {
        chunk: 16,
        like: Some(DType::I16),
        ..WriteOptions::default()
    };
    write(&out, &v, &opts, &|_, _| {
        calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    })
    .unwrap();
    assert!(is_store(&out));
    // 5·4·3 level-0 chunks, 3·2·2, 2·1·1, 1.
    assert_eq!(calls.into_inner(), 60 + 12 + 2 + 1);
    let got = load(&out).unwrap();
    assert_same(&got.volume, &v);
    assert_eq!(got.info.dtype, "int16");
    assert!(got.info.has_patient_orientation);
    assert!(
        got.info.notes.iter().any(|n| n.contains("brickcast's attributes")),
        "{:?}",
        got.info.notes
    );
    // Metadata: int16 level 0, four levels, the chunk min/max of chunk (0,0,0).
    let meta: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("0/zarr.json")).unwrap()).unwrap();
    assert_eq!(meta["data_type"], "int16");
    assert_eq!(meta["chunk_grid"]["configuration"]["chunk_shape"], json!([16, 16, 16]));
    let mm = &meta["attributes"]["brickcast"]["chunk_min_max"];
    assert_eq!(mm["chunks"], json!([3, 4, 5]));
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    for k in 0..16 {
        for j in 0..16 {
            for i in 0..16 {
                lo = lo.min(v.value(i, j, k));
                hi = hi.max(v.value(i, j, k));
            }
        }
    }
    assert_eq!((mm["min"][0].as_f64().unwrap(), mm["max"][0].as_f64().unwrap()), (lo, hi));
    assert!(out.join("3/zarr.json").exists() && !out.join("4").exists());
    let group: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("zarr.json")).unwrap()).unwrap();
    assert_eq!(group["attributes"]["ome"]["version"], "0.5");
    // No temporary left, and an existing output is refused.
    let names: Vec<_> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names.len(), 1, "{names:?}");
    assert!(write(&out, &v, &opts, &|_, _| {}).is_err());
}

#[test]
fn unsigned_and_quantized_volumes_round_trip() {
    let d = scratch("kinds");
    let g = Geometry::default();
    let bytes: Vec<u8> = (0..4 * 5 * 6).map(|n| (n * 7 % 251) as u8).collect();
    let u8v = Volume::from_u8([4, 5, 6], &bytes, g).unwrap();
    let floats: Vec<f32> = (0..4 * 5 * 6).map(|n| n as f32 * 0.37 - 3.0).collect();
    let f32v = Volume::from_f32([4, 5, 6], &floats, g).unwrap();
    for (name, v, like, want) in [("u8", &u8v, Some(DType::U8), "uint8"), ("f", &f32v, Some(DType::F32), "float64")] {
        let out = d.join(format!("{name}.ome.zarr"));
        let opts = WriteOptions {
            like,
            ..WriteOptions::default()
        };
        write(&out, v, &opts, &|_, _| {}).unwrap();
        let got = load(&out).unwrap();
        assert_eq!(got.info.dtype, want);
        assert_eq!(got.volume.data(), v.data(), "{name}");
        assert_eq!(got.volume.geometry(), v.geometry());
    }
}

/// A NGFF 0.5 group at `dir` whose level 0 is `array_json` (an array's `zarr.json`).
fn ngff_group(dir: &Path, axes: serde_json::Value, scale: serde_json::Value) {
    let store = Arc::new(FilesystemStore::new(dir).unwrap());
    let attrs = json!({"ome": {"version": "0.5", "multiscales": [{
        "axes": axes,
        "datasets": [{"path": "0", "coordinateTransformations": [{"type": "scale", "scale": scale},
            {"type": "translation", "translation": [1.0, 2.0, 3.0]}]}]}]}});
    GroupBuilder::new()
        .attributes(attrs.as_object().unwrap().clone())
        .build(store, "/")
        .unwrap()
        .store_metadata()
        .unwrap();
}

fn space(names: &[&str], unit: &str) -> serde_json::Value {
    json!(names
        .iter()
        .map(|n| json!({"name": n, "type": "space", "unit": unit}))
        .collect::<Vec<_>>())
}

/// int16 values of voxel (i, j, k).
fn hu(i: usize, j: usize, k: usize) -> i16 {
    (i as i16 * 3 - j as i16 * 5 + k as i16 * 11) - 1000
}

/// Chunk shape, sharded subchunk shape, codec.
type Case = (Vec<u64>, Option<Vec<u64>>, &'static str);

#[test]
fn stores_of_other_shapes_codecs_and_axis_orders_read() {
    let d = scratch("shapes");
    let (ni, nj, nk) = (9usize, 7usize, 5usize);
    let zyx: Vec<i16> = (0..nk)
        .flat_map(|k| (0..nj).flat_map(move |j| (0..ni).map(move |i| hu(i, j, k))))
        .collect();
    // (chunks, sharded subchunks, codec)
    let cases: [Case; 4] = [
        (vec![1, 7, 9], None, "zstd"), // one slice per chunk
        (vec![4, 4, 4], None, "gzip"),
        (vec![4, 7, 9], Some(vec![2, 7, 3]), "zstd"),
        (vec![2, 3, 2], None, "blosc"),
    ];
    for (n, (chunks, sub, codec)) in cases.into_iter().enumerate() {
        let dir = d.join(format!("{n}.ome.zarr"));
        std::fs::create_dir_all(&dir).unwrap();
        ngff_group(&dir, space(&["z", "y", "x"], "micrometer"), json!([2.0, 1.5, 0.5]));
        let store = Arc::new(FilesystemStore::new(&dir).unwrap());
        let mut b = ArrayBuilder::new(
            vec![nk as u64, nj as u64, ni as u64],
            chunks,
            data_type::int16(),
            FillValueMetadata::from(0i64),
        );
        let c: Arc<dyn zarrs::array::BytesToBytesCodecTraits> = match codec {
            "zstd" => Arc::new(ZstdCodec::new(1, false)),
            "gzip" => Arc::new(GzipCodec::new(5).unwrap()),
            _ => Arc::new(
                zarrs::array::codec::BloscCodec::new(
                    zarrs::array::codec::BloscCompressor::LZ4,
                    5.try_into().unwrap(),
                    None,
                    zarrs::array::codec::BloscShuffleMode::Shuffle,
                    Some(2),
                )
                .unwrap(),
            ),
        };
        b.bytes_to_bytes_codecs(vec![c]);
        if let Some(s) = sub {
            b.subchunk_shape(s);
        }
        let a = b.build(store, "/0").unwrap();
        a.store_metadata().unwrap();
        a.store_array_subset(&a.subset_all(), zyx.clone()).unwrap();
        let got = load(&dir).unwrap_or_else(|e| panic!("case {n}: {e}"));
        let v = &got.volume;
        assert_eq!(v.dims(), [ni, nj, nk]);
        assert_eq!(v.mapping(), ValueMapping::SIGNED16, "case {n}");
        assert_eq!(v.value(8, 6, 4), hu(8, 6, 4) as f64, "case {n}");
        assert_eq!(v.value(1, 2, 3), hu(1, 2, 3) as f64, "case {n}");
        assert_eq!(v.geometry().spacing, [0.5e-3, 1.5e-3, 2.0e-3]);
        assert_eq!(v.geometry().origin, [3.0e-3, 2.0e-3, 1.0e-3]);
        assert!(!got.info.has_patient_orientation);
        assert!(got.info.notes.iter().any(|n| n.contains("identity direction")));
    }
    // x, y, z order (i slowest in memory), with a time axis of one, float32.
    let dir = d.join("xyz.ome.zarr");
    std::fs::create_dir_all(&dir).unwrap();
    let axes = json!([{"name": "t", "type": "time"}, {"name": "x", "type": "space", "unit": "millimeter"},
        {"name": "y", "type": "space", "unit": "millimeter"}, {"name": "z", "type": "space", "unit": "millimeter"}]);
    let store = Arc::new(FilesystemStore::new(&dir).unwrap());
    let attrs = json!({"ome": {"version": "0.5", "multiscales": [{"axes": axes,
        "datasets": [{"path": "s0", "coordinateTransformations": [{"type": "scale", "scale": [1.0, 0.5, 0.6, 0.7]}]}]}]}});
    GroupBuilder::new()
        .attributes(attrs.as_object().unwrap().clone())
        .build(store.clone(), "/")
        .unwrap()
        .store_metadata()
        .unwrap();
    let a = ArrayBuilder::new(
        vec![1, ni as u64, nj as u64, nk as u64],
        vec![1, 4, 4, 4],
        data_type::float32(),
        FillValueMetadata::from(0.0f64),
    )
    .build(store, "/s0")
    .unwrap();
    a.store_metadata().unwrap();
    let xyz: Vec<f32> = (0..ni)
        .flat_map(|i| (0..nj).flat_map(move |j| (0..nk).map(move |k| hu(i, j, k) as f32)))
        .collect();
    a.store_array_subset(&a.subset_all(), xyz).unwrap();
    let got = load(&dir).unwrap();
    assert_eq!(got.volume.dims(), [ni, nj, nk]);
    assert_eq!(got.volume.geometry().spacing, [0.5, 0.6, 0.7]);
    assert_eq!(got.info.dtype, "float32");
    for (i, j, k) in [(0, 0, 0), (8, 6, 4), (3, 1, 2)] {
        assert!((got.volume.value(i, j, k) - hu(i, j, k) as f64).abs() < 1e-9, "{i} {j} {k}");
    }
}

/// Writes a NGFF 0.5 store whose level-0 `zarr.json` is `array` (no chunks).
fn fake_store(d: &Path, name: &str, axes: serde_json::Value, array: serde_json::Value) -> PathBuf {
    let dir = d.join(name);
    std::fs::create_dir_all(dir.join("0")).unwrap();
    let n = axes.as_array().unwrap().len();
    ngff_group(&dir, axes, json!(vec![1.0; n]));
    if n != 3 {
        // ngff_group's translation has 3 values: rewrite for other axis counts.
        let p = dir.join("zarr.json");
        let mut g: serde_json::Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
        g["attributes"]["ome"]["multiscales"][0]["datasets"][0]["coordinateTransformations"][1]["translation"] = json!(vec![0.0; n]);
        std::fs::write(&p, g.to_string()).unwrap();
    }
    std::fs::write(dir.join("0/zarr.json"), array.to_string()).unwrap();
    dir
}

fn array_json(shape: serde_json::Value, chunks: serde_json::Value, dtype: &str, codecs: serde_json::Value) -> serde_json::Value {
    json!({"zarr_format": 3, "node_type": "array", "shape": shape, "data_type": dtype,
        "chunk_grid": {"name": "regular", "configuration": {"chunk_shape": chunks}},
        "chunk_key_encoding": {"name": "default", "configuration": {"separator": "/"}},
        "fill_value": 0, "codecs": codecs})
}

/// Stores that lie or use what brickcast lacks: (what, store, text the error must contain).
fn bad_stores(d: &Path) -> Vec<(&'static str, PathBuf, &'static str)> {
    let bytes = json!([{"name": "bytes", "configuration": {"endian": "little"}}]);
    let zyx = space(&["z", "y", "x"], "millimeter");
    vec![
        (
            "absurd shape",
            fake_store(
                d,
                "huge",
                zyx.clone(),
                array_json(json!([100000, 100000, 100000]), json!([32, 32, 32]), "uint16", bytes.clone()),
            ),
            "too large",
        ),
        (
            "shape that overflows",
            fake_store(
                d,
                "overflow",
                zyx.clone(),
                array_json(json!([u64::MAX, u64::MAX, 4]), json!([32, 32, 32]), "uint16", bytes.clone()),
            ),
            "",
        ),
        (
            "absurd chunk",
            fake_store(
                d,
                "chunk",
                zyx.clone(),
                array_json(json!([64, 64, 64]), json!([1 << 20, 1 << 20, 1 << 20]), "uint16", bytes.clone()),
            ),
            "chunk shape",
        ),
        (
            "unknown codec",
            fake_store(
                d,
                "codec",
                zyx.clone(),
                array_json(
                    json!([8, 8, 8]),
                    json!([4, 4, 4]),
                    "uint16",
                    json!([{"name": "bytes", "configuration": {"endian": "little"}}, {"name": "lzfancy"}]),
                ),
            ),
            "lzfancy",
        ),
        (
            "unsupported dtype",
            fake_store(
                d,
                "int64",
                zyx.clone(),
                array_json(json!([8, 8, 8]), json!([4, 4, 4]), "int64", bytes.clone()),
            ),
            "int64",
        ),
        (
            "axes that lie",
            fake_store(
                d,
                "axes",
                zyx.clone(),
                array_json(json!([8, 8]), json!([4, 4]), "uint16", bytes.clone()),
            ),
            "2 dimensions",
        ),
        (
            "two channels",
            fake_store(
                d,
                "channels",
                json!([{"name": "c", "type": "channel"}, {"name": "z", "type": "space"}, {"name": "y", "type": "space"}, {"name": "x", "type": "space"}]),
                array_json(json!([2, 8, 8, 8]), json!([1, 4, 4, 4]), "uint16", bytes.clone()),
            ),
            "one channel",
        ),
        (
            "unknown unit",
            fake_store(
                d,
                "unit",
                space(&["z", "y", "x"], "parsnip"),
                array_json(json!([8, 8, 8]), json!([4, 4, 4]), "uint16", bytes.clone()),
            ),
            "parsnip",
        ),
    ]
}

#[test]
fn bad_stores_are_typed_errors_naming_the_store() {
    let d = scratch("bad");
    for (what, path, needle) in bad_stores(&d) {
        let e = match load(&path) {
            Ok(_) => panic!("{what}: loaded"),
            Err(e) => e,
        };
        assert_eq!(e.path, path, "{what}");
        let msg = e.to_string();
        assert!(msg.contains(needle), "{what}: {msg}");
        let typed = matches!(e.kind, ErrorKind::Invalid(_) | ErrorKind::Unsupported(_) | ErrorKind::Volume(_));
        assert!(typed, "{what}: {:?}", e.kind);
        if what == "unknown codec" || what == "unsupported dtype" || what == "two channels" {
            assert!(matches!(e.kind, ErrorKind::Unsupported(_)), "{what}: {:?}", e.kind);
        }
    }
}

#[test]
fn missing_chunks_are_fill_and_bad_chunks_are_errors() {
    let d = scratch("chunks");
    let dir = d.join("s.ome.zarr");
    std::fs::create_dir_all(&dir).unwrap();
    ngff_group(&dir, space(&["z", "y", "x"], "millimeter"), json!([1.0, 1.0, 1.0]));
    let store = Arc::new(FilesystemStore::new(&dir).unwrap());
    let build = |at: &str, chunk: u64| {
        let mut b = ArrayBuilder::new(vec![8, 8, 8], vec![chunk; 3], data_type::uint16(), FillValueMetadata::from(7i64));
        b.bytes_to_bytes_codecs(vec![Arc::new(ZstdCodec::new(1, false))]);
        let a = b.build(store.clone(), at).unwrap();
        a.store_metadata().unwrap();
        a.store_array_subset(&a.subset_all(), (0..512u16).map(|v| v + 100).collect::<Vec<_>>())
            .unwrap();
        a
    };
    build("/0", 4);
    build("/big", 8);
    // A missing chunk reads as the fill value.
    std::fs::remove_file(dir.join("0/c/1/1/1")).unwrap();
    let v = load(&dir).unwrap().volume;
    assert_eq!(v.get(0, 0, 0), 100);
    assert_eq!(v.get(7, 7, 7), 7);
    assert_eq!(v.get(3, 3, 3), 100 + 3 * 64 + 3 * 8 + 3);
    // A chunk that decompresses to more than a chunk: an error, not a panic.
    std::fs::copy(dir.join("big/c/0/0/0"), dir.join("0/c/0/0/0")).unwrap();
    let e = load(&dir).unwrap_err();
    assert_eq!(e.path, dir);
    // A chunk of garbage.
    std::fs::write(dir.join("0/c/0/0/0"), b"not zstd at all").unwrap();
    let e = load(&dir).unwrap_err();
    assert!(e.to_string().contains("reading slices"), "{e}");
    // Not a store at all.
    let empty = d.join("empty.zarr");
    std::fs::create_dir_all(&empty).unwrap();
    assert!(load(&empty).is_err());
}
