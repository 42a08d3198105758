//! OME-Zarr out (`brickcast convert … -o x.ome.zarr`): NGFF 0.5 on Zarr v3,
//! written with zarrs.
//!
//! Layout: a group (`zarr.json`) whose `ome` attributes hold one multiscale
//! image with axes z, y, x (space, millimeter) and arrays `0`, `1`, … :
//! level 0 is the volume, each next level its 2× mean downsampling (rounded,
//! the last partial voxel averaging what there is), down to the first level
//! that fits in one chunk. Chunks are cubes of `chunk` voxels (brickcast's
//! brick edge, 32 by default; smaller at levels smaller than that), zstd
//! compressed; chunks equal to the fill value (0) are not written, as Zarr
//! allows.
//!
//! Values: the data values in the narrowest exact type, by the rule of the
//! `.vti` writer (`vti::write::Kind`): the source's type when it still holds
//! every value (int16 HU stay int16, uint8 stays uint8), float64 for
//! quantized floats (`stored · scale + offset`; reading the store back gives
//! the same stored values when they span the 16-bit range, as the quantizer
//! leaves them).
//!
//! brickcast's attributes (key `brickcast`): on the group, `origin` (LPS mm
//! of voxel 0), `direction` (row-major; columns are i, j, k's LPS
//! directions), `spacing`, and the source's format, dtype, modality and
//! description; on each array, `chunk_min_max` — the `min` and `max` data
//! value of every chunk, in C order over the chunk grid `chunks` (z, y, x) —
//! so the acceleration structures can be built without a pass over voxels.
//! The NGFF translation is the origin in the volume's own axes
//! (`directionᵀ · origin`), so tools that ignore brickcast's attributes place
//! an axis-aligned volume where brickcast does, and a rotated one rotated back.
//!
//! Written to `NAME.<pid>.tmp` beside the target and renamed at the end:
//! nothing is left half-written. Departure: conversion is in memory (the
//! loaded volume plus the pyramid, ≤ 1/7 more); slab streaming for inputs
//! larger than RAM comes with the out-of-core work.

use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use brickcast_core::Volume;
use rayon::prelude::*;
use serde_json::{json, Map, Value};
use zarrs::array::codec::ZstdCodec;
use zarrs::array::{data_type, Array, ArrayBuilder, ArrayBytes, DataType, FillValueMetadata};
use zarrs::filesystem::FilesystemStore;
use zarrs::group::GroupBuilder;

use super::ATTRIBUTES_KEY;
use crate::error::Error;
use crate::sample::DType;
use crate::vti::write::Kind;

/// What to write besides the voxels.
#[derive(Clone, Debug)]
pub struct WriteOptions {
    /// Chunk edge in voxels (brickcast's brick edge).
    pub chunk: usize,
    /// zstd level.
    pub zstd_level: i32,
    /// The source's element type: kept when it holds every value.
    pub like: Option<DType>,
    /// Source format, modality and description, kept in brickcast's attributes.
    pub source_format: String,
    pub modality: Option<String>,
    pub description: Option<String>,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions {
            chunk: 32,
            zstd_level: 3,
            like: None,
            source_format: String::new(),
            modality: None,
            description: None,
        }
    }
}

/// One pyramid level: dims (i, j, k) and stored samples, i fastest.
struct Level {
    dims: [usize; 3],
    data: Vec<u16>,
}

/// Writes `volume` as an OME-Zarr store at `path` (a directory that must not
/// exist yet). `progress(done, total)` is called, from worker threads, as
/// chunks are written.
pub fn write(path: &Path, volume: &Volume, opts: &WriteOptions, progress: &(dyn Fn(u64, u64) + Sync)) -> Result<(), Error> {
    if !(2..=4096).contains(&opts.chunk) {
        return Err(Error::invalid(
            path,
            format!("chunk edge {} is out of range (2..=4096)", opts.chunk),
        ));
    }
    // A chunk the reader would refuse (super::MAX_CHUNK_BYTES decoded) is refused here.
    let dtype = Kind::for_volume(volume, opts.like).dtype();
    let chunk_bytes = volume
        .dims()
        .iter()
        .fold(dtype.size() as u64, |b, &d| b.saturating_mul(d.min(opts.chunk) as u64));
    if chunk_bytes > super::MAX_CHUNK_BYTES {
        return Err(Error::invalid(
            path,
            format!(
                "chunk edge {} makes chunks of {} MiB of {dtype}, over the {} MiB a chunk may hold: choose a smaller --chunk",
                opts.chunk,
                chunk_bytes >> 20,
                super::MAX_CHUNK_BYTES >> 20
            ),
        ));
    }
    if path.exists() {
        return Err(Error::invalid(path, "exists already: remove it or choose another name"));
    }
    let tmp = crate::atomic::temp_path_for(path);
    let _ = std::fs::remove_dir_all(&tmp);
    let r = write_store(&tmp, volume, opts, progress).and_then(|_| std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e)));
    if r.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    r
}

fn write_store(tmp: &Path, volume: &Volume, opts: &WriteOptions, progress: &(dyn Fn(u64, u64) + Sync)) -> Result<(), Error> {
    std::fs::create_dir_all(tmp).map_err(|e| Error::io(tmp, e))?;
    let store = Arc::new(FilesystemStore::new(tmp).map_err(|e| Error::invalid(tmp, format!("cannot make a Zarr store: {e}")))?);
    let kind = Kind::for_volume(volume, opts.like);
    let levels = pyramid(volume, opts.chunk);
    let total: u64 = levels.iter().map(|l| chunk_count(l.dims, opts.chunk)).sum();
    let done = AtomicU64::new(0);
    let zerr = |e: &dyn std::fmt::Display| Error::invalid(tmp, format!("writing the store: {e}"));
    for (n, level) in levels.iter().enumerate() {
        let array = level_array(&store, &format!("/{n}"), level, kind, opts).map_err(|e| zerr(&e))?;
        let minmax = write_chunks(&array, level, kind, opts.chunk, &|| {
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
        })
        .map_err(|e| zerr(&e))?;
        let mut array = array;
        array.attributes_mut().insert(ATTRIBUTES_KEY.into(), minmax);
        array.store_metadata().map_err(|e| zerr(&e))?;
    }
    let attrs = group_attributes(volume, &levels, opts);
    let group = GroupBuilder::new()
        .attributes(attrs)
        .build(store.clone(), "/")
        .map_err(|e| zerr(&e))?;
    group.store_metadata().map_err(|e| zerr(&e))?;
    Ok(())
}

/// Level 0 and its 2× mean downsamplings, down to one chunk.
fn pyramid(volume: &Volume, chunk: usize) -> Vec<Level> {
    let mut levels = vec![Level {
        dims: volume.dims(),
        data: volume.data().to_vec(),
    }];
    while levels.last().is_some_and(|l| l.dims.iter().any(|&d| d > chunk)) {
        let next = downsample(levels.last().expect("non-empty"));
        levels.push(next);
    }
    levels
}

/// 2× mean downsampling (rounded half up; a partial block averages its voxels).
fn downsample(l: &Level) -> Level {
    let [ni, nj, nk] = l.dims;
    let dims = l.dims.map(|d| d.div_ceil(2));
    let [mi, mj, _] = dims;
    let mut data = vec![0u16; dims.iter().product()];
    data.par_chunks_mut(mi * mj).enumerate().for_each(|(k, slice)| {
        for j in 0..mj {
            for i in 0..mi {
                let (mut sum, mut n) = (0u32, 0u32);
                for kk in 2 * k..(2 * k + 2).min(nk) {
                    for jj in 2 * j..(2 * j + 2).min(nj) {
                        for ii in 2 * i..(2 * i + 2).min(ni) {
                            sum += l.data[(kk * nj + jj) * ni + ii] as u32;
                            n += 1;
                        }
                    }
                }
                slice[j * mi + i] = ((sum + n / 2) / n) as u16;
            }
        }
    });
    Level { dims, data }
}

fn chunk_count(dims: [usize; 3], chunk: usize) -> u64 {
    dims.iter().map(|&d| d.div_ceil(chunk.min(d)) as u64).product()
}

fn zarr_type(d: DType) -> (DataType, FillValueMetadata) {
    let t = match d {
        DType::U8 => data_type::uint8(),
        DType::I8 => data_type::int8(),
        DType::U16 => data_type::uint16(),
        DType::I16 => data_type::int16(),
        DType::U32 => data_type::uint32(),
        DType::I32 => data_type::int32(),
        DType::F32 => data_type::float32(),
        DType::F64 => data_type::float64(),
    };
    let fill = if matches!(d, DType::F32 | DType::F64) {
        FillValueMetadata::from(0.0f64)
    } else {
        FillValueMetadata::from(0i64)
    };
    (t, fill)
}

/// The (not yet stored) array of one level: z, y, x; cubic chunks; zstd.
fn level_array(
    store: &Arc<FilesystemStore>,
    at: &str,
    level: &Level,
    kind: Kind,
    opts: &WriteOptions,
) -> Result<Array<FilesystemStore>, zarrs::array::ArrayCreateError> {
    let [ni, nj, nk] = level.dims;
    let c = opts.chunk as u64;
    let shape = vec![nk as u64, nj as u64, ni as u64];
    let chunks: Vec<u64> = shape.iter().map(|&d| c.min(d)).collect();
    let (dtype, fill) = zarr_type(kind.dtype());
    ArrayBuilder::new(shape, chunks, dtype, fill)
        .bytes_to_bytes_codecs(vec![Arc::new(ZstdCodec::new(opts.zstd_level, false))])
        .dimension_names(["z", "y", "x"].into())
        .build(store.clone(), at)
}

/// Encodes and stores every chunk (in parallel); returns the level's
/// `chunk_min_max` attribute.
fn write_chunks(
    array: &Array<FilesystemStore>,
    level: &Level,
    kind: Kind,
    chunk: usize,
    tick: &(dyn Fn() + Sync),
) -> Result<Value, zarrs::array::ArrayError> {
    let [ni, nj, nk] = level.dims;
    let c = [ni, nj, nk].map(|d| chunk.min(d));
    let grid = [0, 1, 2].map(|a| level.dims[a].div_ceil(c[a]));
    let count = grid[0] * grid[1] * grid[2];
    let size = kind.dtype().size();
    let ranges: Vec<(u16, u16)> = (0..count)
        .into_par_iter()
        .map(|n| {
            // C order over (z, y, x) chunk indices.
            let (ci, cj, ck) = (n % grid[0], n / grid[0] % grid[1], n / (grid[0] * grid[1]));
            let mut bytes = Vec::with_capacity(c[0] * c[1] * c[2] * size);
            let (mut lo, mut hi) = (u16::MAX, u16::MIN);
            let pad = vec![0u8; c[0] * size];
            for k in ck * c[2]..(ck + 1) * c[2] {
                for j in cj * c[1]..(cj + 1) * c[1] {
                    if k >= nk || j >= nj {
                        bytes.extend_from_slice(&pad);
                        continue;
                    }
                    let i0 = ci * c[0];
                    let i1 = (i0 + c[0]).min(ni);
                    let row = &level.data[(k * nj + j) * ni + i0..(k * nj + j) * ni + i1];
                    row.iter().for_each(|&s| (lo, hi) = (lo.min(s), hi.max(s)));
                    kind.encode(row, &mut bytes);
                    bytes.resize(bytes.len() + (c[0] - (i1 - i0)) * size, 0);
                }
            }
            array.store_chunk(&[ck as u64, cj as u64, ci as u64], ArrayBytes::new_flen(bytes))?;
            tick();
            Ok((lo, hi))
        })
        .collect::<Result<_, zarrs::array::ArrayError>>()?;
    // `ranges` is in C order over (z, y, x) chunk indices: n = (ck·gj + cj)·gi + ci.
    let value = |s: u16| kind_value(kind, s);
    Ok(json!({"chunk_min_max": {
        "chunks": [grid[2], grid[1], grid[0]],
        "min": ranges.iter().map(|r| value(r.0)).collect::<Vec<_>>(),
        "max": ranges.iter().map(|r| value(r.1)).collect::<Vec<_>>(),
    }}))
}

/// The written data value of a stored sample, as JSON.
fn kind_value(kind: Kind, s: u16) -> Value {
    let mut b = Vec::with_capacity(8);
    kind.encode(&[s], &mut b);
    let arr = |n: usize| {
        let mut a = [0u8; 8];
        a[..n].copy_from_slice(&b[..n]);
        a
    };
    match kind.dtype() {
        DType::U8 => json!(b[0]),
        DType::I8 => json!(b[0] as i8),
        DType::U16 => json!(u16::from_le_bytes([b[0], b[1]])),
        DType::I16 => json!(i16::from_le_bytes([b[0], b[1]])),
        DType::U32 => json!(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        DType::I32 => json!(i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        DType::F32 => json!(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        DType::F64 => json!(f64::from_le_bytes(arr(8))),
    }
}

/// The group's `ome` (NGFF 0.5 multiscale) and `brickcast` attributes.
fn group_attributes(volume: &Volume, levels: &[Level], opts: &WriteOptions) -> Map<String, Value> {
    let g = volume.geometry();
    let d = g.direction;
    // The origin in the volume's own axes: directionᵀ · origin.
    let local: [f64; 3] = [0, 1, 2].map(|c| (0..3).map(|r| d.m[r][c] * g.origin[r]).sum());
    let datasets: Vec<Value> = levels
        .iter()
        .enumerate()
        .map(|(n, _)| {
            let f = (1u64 << n) as f64;
            // A level-n voxel is the mean of 2ⁿ level-0 voxels: its centre moves by (2ⁿ − 1)/2 of them.
            let t = [0, 1, 2].map(|a| local[a] + (f - 1.0) / 2.0 * g.spacing[a]);
            json!({"path": n.to_string(), "coordinateTransformations": [
                {"type": "scale", "scale": [g.spacing[2] * f, g.spacing[1] * f, g.spacing[0] * f]},
                {"type": "translation", "translation": [t[2], t[1], t[0]]},
            ]})
        })
        .collect();
    let axis = |n: &str| json!({"name": n, "type": "space", "unit": "millimeter"});
    let ome = json!({
        "version": "0.5",
        "multiscales": [{
            "name": opts.description.clone().unwrap_or_else(|| "brickcast".into()),
            "axes": [axis("z"), axis("y"), axis("x")],
            "datasets": datasets,
            "type": "mean",
            "metadata": {"description": "2x mean downsampling per level", "method": "brickcast convert"},
        }],
    });
    let brickcast = json!({
        "version": 1,
        "writer": format!("brickcast {}", env!("CARGO_PKG_VERSION")),
        "space": "LPS",
        "origin": g.origin,
        "direction": d.m,
        "spacing": g.spacing,
        "source_format": opts.source_format,
        "source_dtype": opts.like.map(DType::name),
        "modality": opts.modality,
        "description": opts.description,
    });
    let mut m = Map::new();
    m.insert("ome".into(), ome);
    m.insert(ATTRIBUTES_KEY.into(), brickcast);
    m
}
