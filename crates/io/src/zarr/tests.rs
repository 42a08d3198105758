//! OME-Zarr: round trips through the writer, stores written with zarrs in
//! other shapes, and bad stores (each a typed error, never a panic).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use brickcast_core::math::{Mat3, Point3, Vec3};
use brickcast_core::phantom::phantom;
use brickcast_core::{Geometry, ValueMapping, Volume};
use serde_json::json;
use zarrs::array::codec::{GzipCodec, ZstdCodec};
use zarrs::array::{data_type, ArrayBuilder, FillValueMetadata};
use zarrs::filesystem::FilesystemStore;
use zarrs::group::GroupBuilder;

use super::write::{write, WriteOptions};
use super::{is_store, load, memory_estimate, LevelChoice};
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
    let got = load(&out, LevelChoice::default()).unwrap();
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
fn a_level_or_a_memory_budget_loads_a_coarser_level_where_it_lies() {
    let d = scratch("levels");
    let mut v = phantom([70, 50, 37]).unwrap();
    v.set_geometry(rotated()).unwrap();
    let out = d.join("p.ome.zarr");
    let opts = WriteOptions {
        chunk: 16,
        like: Some(DType::I16),
        ..WriteOptions::default()
    };
    write(&out, &v, &opts, &|_, _| {}).unwrap();
    let at = |level, budget| load(&out, LevelChoice { level, budget });
    let one = at(Some(1), None).unwrap();
    let g = one.volume.geometry();
    assert_eq!(one.volume.dims(), [35, 25, 19]);
    assert_eq!(g.spacing, [1.4, 1.6, 2.5]);
    assert_eq!(g.direction, rotated().direction);
    // Level 1's voxel 0 is the mean of level 0's first 2×2×2: its centre is level 0's index (0.5, 0.5, 0.5).
    let want = rotated().world_from_voxel().apply_point(Point3::new(0.5, 0.5, 0.5));
    for (a, w) in [want.x, want.y, want.z].iter().enumerate() {
        assert!((g.origin[a] - w).abs() < 1e-9, "origin {:?} vs {want:?}", g.origin);
    }
    let mean: f64 = (0..8).map(|n| v.value(n & 1, n >> 1 & 1, n >> 2 & 1)).sum::<f64>() / 8.0;
    assert!(
        (one.volume.value(0, 0, 0) - mean).abs() <= 0.5,
        "{} vs {mean}",
        one.volume.value(0, 0, 0)
    );
    assert!(one.info.notes[0].contains("level 1 ('/1') of 4"), "{:?}", one.info.notes);
    assert!(
        one.info.notes.iter().any(|n| n.contains("levels (memory to render): 0: 70×50×37")),
        "{:?}",
        one.info.notes
    );
    // A budget just under level 0's need loads level 1, and says why.
    let fit = at(None, Some(memory_estimate([70, 50, 37]) - 1)).unwrap();
    assert_eq!(fit.volume.dims(), [35, 25, 19]);
    assert!(
        fit.info.notes.iter().any(|n| n.contains("finest within the memory budget")),
        "{:?}",
        fit.info.notes
    );
    assert_eq!(at(None, Some(memory_estimate([70, 50, 37]))).unwrap().volume.dims(), [70, 50, 37]);
    // Too small a budget, a level that is not there, a level over the budget.
    let e = at(None, Some(100)).unwrap_err().to_string();
    assert!(e.contains("coarsest level (3: 9×7×5)") && e.contains("p.ome.zarr"), "{e}");
    let e = at(Some(4), None).unwrap_err().to_string();
    assert!(e.contains("level 4 requested, but the store has levels 0 to 3"), "{e}");
    let e = at(Some(0), Some(memory_estimate([35, 25, 19]))).unwrap_err().to_string();
    assert!(e.contains("more than the memory budget"), "{e}");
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
        let got = load(&out, LevelChoice::default()).unwrap();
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

/// Array `0` of int16 `zyx` values, of `shape` (z, y, x), in the store at `dir`.
fn write_int16_array(dir: &Path, shape: [usize; 3], (chunks, sub, codec): Case, zyx: &[i16]) {
    let store = Arc::new(FilesystemStore::new(dir).unwrap());
    let mut b = ArrayBuilder::new(
        shape.iter().map(|&v| v as u64).collect::<Vec<u64>>(),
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
    a.store_array_subset(&a.subset_all(), zyx.to_vec()).unwrap();
}

#[test]
fn stores_of_other_shapes_codecs_and_axis_orders_read() {
    let d = scratch("shapes");
    let base = serve(d.clone());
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
        let sharded = sub.is_some();
        let dir = d.join(format!("{n}.ome.zarr"));
        std::fs::create_dir_all(&dir).unwrap();
        ngff_group(&dir, space(&["z", "y", "x"], "micrometer"), json!([2.0, 1.5, 0.5]));
        write_int16_array(&dir, [nk, nj, ni], (chunks, sub, codec), &zyx);
        let got = load(&dir, LevelChoice::default()).unwrap_or_else(|e| panic!("case {n}: {e}"));
        // The same store over HTTP (the sharded one through range requests).
        let url = PathBuf::from(format!("{base}/{n}.ome.zarr"));
        let remote = load(&url, LevelChoice::default()).unwrap_or_else(|e| panic!("case {n} over HTTP: {e}"));
        assert_same(&remote.volume, &got.volume);
        if sharded {
            assert!(
                PARTIAL_REPLIES.load(std::sync::atomic::Ordering::Relaxed) > 0,
                "no range request for the shard"
            );
        }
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
    let got = load(&dir, LevelChoice::default()).unwrap();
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
        let e = match load(&path, LevelChoice::default()) {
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
    let v = load(&dir, LevelChoice::default()).unwrap().volume;
    assert_eq!(v.get(0, 0, 0), 100);
    assert_eq!(v.get(7, 7, 7), 7);
    assert_eq!(v.get(3, 3, 3), 100 + 3 * 64 + 3 * 8 + 3);
    // A chunk that decompresses to more than a chunk: an error, not a panic.
    std::fs::copy(dir.join("big/c/0/0/0"), dir.join("0/c/0/0/0")).unwrap();
    let e = load(&dir, LevelChoice::default()).unwrap_err();
    assert_eq!(e.path, dir);
    // A chunk of garbage.
    std::fs::write(dir.join("0/c/0/0/0"), b"not zstd at all").unwrap();
    let e = load(&dir, LevelChoice::default()).unwrap_err();
    assert!(e.to_string().contains("reading slices"), "{e}");
    // Not a store at all.
    let empty = d.join("empty.zarr");
    std::fs::create_dir_all(&empty).unwrap();
    assert!(load(&empty, LevelChoice::default()).is_err());
}

/// Range requests the test servers answered with 206 (all tests).
static PARTIAL_REPLIES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// Serves `dir` over HTTP/1.1 on loopback (GET with or without a `Range`,
/// HEAD; 404 for what is not a file), a thread per connection; the base URL.
fn serve(dir: PathBuf) -> String {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    std::thread::spawn(move || {
        for stream in listener.incoming().flatten() {
            let dir = dir.clone();
            std::thread::spawn(move || serve_connection(stream, &dir));
        }
    });
    format!("http://{addr}")
}

fn serve_connection(mut stream: std::net::TcpStream, dir: &Path) {
    use std::io::{BufRead, Write};
    let mut reader = std::io::BufReader::new(stream.try_clone().unwrap());
    loop {
        let mut request = String::new();
        if reader.read_line(&mut request).unwrap_or(0) == 0 {
            return;
        }
        let mut words = request.split_whitespace();
        let (method, target) = (words.next().unwrap_or("").to_string(), words.next().unwrap_or("/").to_string());
        let mut range = None;
        loop {
            let mut header = String::new();
            if reader.read_line(&mut header).unwrap_or(0) == 0 {
                return;
            }
            if header.trim().is_empty() {
                break;
            }
            if let Some(v) = header.to_ascii_lowercase().strip_prefix("range: bytes=") {
                range = v.trim().split_once('-').map(|(a, b)| (a.to_string(), b.to_string()));
            }
        }
        let file = dir.join(target.trim_start_matches('/'));
        let reply = match std::fs::read(&file) {
            Ok(body) if file.is_file() => {
                // Ranges as RFC 9110: "a-b", "a-", "-n" (suffix).
                let n = body.len();
                let (status, part) = match &range {
                    None => ("200 OK", &body[..]),
                    Some((a, b)) => {
                        let (start, end) = match (a.parse::<usize>(), b.parse::<usize>()) {
                            (Ok(a), Ok(b)) => (a, (b + 1).min(n)),
                            (Ok(a), Err(_)) => (a, n),
                            (Err(_), Ok(s)) => (n.saturating_sub(s), n),
                            _ => (0, n),
                        };
                        PARTIAL_REPLIES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        ("206 Partial Content", &body[start.min(end)..end])
                    }
                };
                let head = format!("HTTP/1.1 {status}\r\nContent-Length: {}\r\n\r\n", part.len());
                stream.write_all(head.as_bytes()).and_then(|_| match method.as_str() {
                    "GET" => stream.write_all(part),
                    _ => Ok(()),
                })
            }
            _ => stream.write_all(b"HTTP/1.1 404 Not Found\r\nContent-Length: 0\r\n\r\n"),
        };
        if reply.is_err() {
            return;
        }
    }
}

#[test]
fn a_store_served_over_http_loads_like_the_local_one() {
    let d = scratch("http");
    let mut v = phantom([40, 30, 20]).unwrap();
    v.set_geometry(rotated()).unwrap();
    let opts = WriteOptions {
        chunk: 16,
        like: Some(DType::I16),
        ..WriteOptions::default()
    };
    write(&d.join("p.ome.zarr"), &v, &opts, &|_, _| {}).unwrap();
    let base = serve(d.clone());
    let url = PathBuf::from(format!("{base}/p.ome.zarr"));
    let got = load(&url, LevelChoice::default()).unwrap();
    assert_same(&got.volume, &v);
    assert!(got.info.has_patient_orientation);
    let local = load(
        &d.join("p.ome.zarr"),
        LevelChoice {
            level: Some(1),
            budget: None,
        },
    )
    .unwrap();
    let remote = load(
        &url,
        LevelChoice {
            level: Some(1),
            budget: None,
        },
    )
    .unwrap();
    assert_same(&remote.volume, &local.volume);
    // Through the format dispatch too, and clear errors for what is not there.
    let opts = crate::LoadOptions::default();
    assert_same(&crate::load(&url, &opts).unwrap().volume, &v);
    let missing = PathBuf::from(format!("{base}/nothing.ome.zarr"));
    let e = crate::load(&missing, &opts).unwrap_err().to_string();
    assert!(e.contains("nothing.ome.zarr") && e.contains("no Zarr group or array"), "{e}");
    let closed = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let a = l.local_addr().unwrap();
        drop(l);
        PathBuf::from(format!("http://{a}/p.ome.zarr"))
    };
    let e = crate::load(&closed, &opts).unwrap_err().to_string();
    assert!(e.contains(&format!("GET {}/", closed.display())), "{e}");
}
