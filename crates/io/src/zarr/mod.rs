//! OME-Zarr (NGFF) in and out: a local store directory (`x.ome.zarr`, or
//! any directory holding `zarr.json`, `.zattrs` or `.zgroup`) or an
//! `http(s)://` URL of one, read with the
//! `zarrs` crate family (chunks, codecs, sharding and Zarr v2/v3 metadata
//! are zarrs'; only the NGFF `multiscales` JSON is parsed here, in `meta`).
//! `write` writes stores (`brickcast convert … -o x.ome.zarr`).
//!
//! Reads: NGFF 0.4 on Zarr v2 and NGFF 0.5 on Zarr v3 (0.3's name-only axes
//! too), sharded or not, any chunk shape; codecs blosc, zstd, gzip (and
//! transpose, crc32c, which sharding indexes use); element types uint8, int8,
//! uint16, int16, uint32, int32, float32, float64, stored as every loader
//! stores them (`stream::decode`: int16 exact as `SIGNED16`, floats
//! quantized). A missing chunk is the array's fill value (Zarr's rule). A
//! group without `multiscales` that is itself a 3D array is read with unit
//! spacing (plain Zarr).
//!
//! Levels ([`LevelChoice`], `--level`, `--memory-budget`): one level of the
//! first multiscale is loaded whole — level 0 by default, the one asked
//! for, or the finest whose [`memory_estimate`] fits the budget. Only the
//! levels' metadata are read to choose: every level is opened and listed
//! in the notes, and only the chosen one must be readable. Each level's spacing and origin come from its own
//! `coordinateTransformations`; brickcast's `origin` attribute names level
//! 0's voxel 0, so a coarser level's origin is moved by the difference of
//! the levels' translations, turned by the direction. This is level of
//! detail for the whole volume, chosen before the frame; per-brick levels
//! while rendering come with the out-of-core reader.
//!
//! Geometry: axes typed `space` (or, untyped, named x/y/z) are i = x, j = y,
//! k = z by name (else in array order, the last one fastest); other axes
//! (time, channel) must have size 1 and are dropped, more than one time
//! point or channel is refused. Spacing and origin are the loaded level's
//! `coordinateTransformations` (scale, then translation, then the
//! multiscale's own), each axis's `unit` converted to mm (no unit: taken as
//! mm, and said so in the notes). NGFF before 0.6 has no orientation: the
//! direction and origin come from brickcast's own `brickcast` attributes when
//! brickcast wrote the store, otherwise the direction is the identity
//! (x → L, y → P, z → S); the notes (`brickcast info`) say which.
//!
//! Boundary checks, before anything is allocated from the metadata: the
//! spatial shape passes `check_dims`, a chunk may hold at most
//! [`MAX_CHUNK_BYTES`] decoded, and data are read in slabs along k of at most
//! [`SLAB_BYTES`] (a whole chunk row when it fits), so a load peaks at the
//! volume plus one slab plus the chunks that slab decodes. zarrs checks
//! every decoded chunk's size against the chunk shape. Every failure is an
//! [`Error`] naming the store. The `zarr` fuzz target (`fuzz/`) feeds
//! arbitrary group and array metadata and chunks through [`load`].
//!
//! Stores over HTTP(S) (`http://…/x.ome.zarr`) are read through [`http`]:
//! one GET per metadata document or chunk (byte ranges for a shard's index
//! and inner chunks), bodies capped, requests timed out.
//!
//! Departures: `--frame` selection of a time point and labels images are
//! not read yet; a store's other multiscales are ignored. For a
//! sharded array the 1 GiB limit applies to the shard (the chunk grid zarrs
//! reports), so stores with larger shards are refused even when their inner
//! chunks are small; and a chunk thicker than a slab is decoded once per
//! slab it spans (slower, not larger). Both are for the out-of-core reader
//! of issue 15 to lift.

pub mod http;
mod meta;
#[cfg(test)]
mod tests;
pub mod write;

use std::path::Path;
use std::sync::Arc;

use brickcast_core::math::{Mat3, Vec3};
use brickcast_core::volume::check_dims;
use brickcast_core::Geometry;
use serde_json::{Map, Value};
use zarrs::array::{data_type, Array, ArrayBytes, ArraySubset, DataType};
use zarrs::filesystem::FilesystemStore;
use zarrs::group::Group;

use crate::error::{Error, ErrorKind};
use crate::loaded::{Loaded, SourceInfo};
use crate::sample::{DType, Endian};
use crate::stream::{self, Sink, Values};
use crate::text::approx_bytes;

/// Largest decoded chunk accepted (a chunk is decoded whole).
pub const MAX_CHUNK_BYTES: u64 = 1 << 30;
/// Bytes of samples read per slab (at least one k-slice).
pub const SLAB_BYTES: u64 = 64 << 20;
/// The attribute key of brickcast's own metadata in a store it wrote.
pub const ATTRIBUTES_KEY: &str = "brickcast";

/// A readable store: a local directory or an HTTP(S) URL.
type Store = zarrs::storage::ReadableStorage;
/// The storage behind [`Store`].
type Storage = dyn zarrs::storage::ReadableStorageTraits;

/// Whether `path` is a Zarr store brickcast should read as OME-Zarr: a
/// directory named `*.zarr` or holding Zarr metadata.
pub fn is_store(path: &Path) -> bool {
    if !path.is_dir() {
        return false;
    }
    let name = path.file_name().map(|n| n.to_string_lossy().to_lowercase()).unwrap_or_default();
    name.ends_with(".zarr")
        || ["zarr.json", ".zattrs", ".zgroup", ".zarray"]
            .iter()
            .any(|f| path.join(f).is_file())
}

/// Where the voxels are: the array and how its axes map to i, j, k.
struct Source {
    array: Array<Storage>,
    /// Array axis of i, j, k.
    spatial: [usize; 3],
    dims: [usize; 3],
    dtype: DType,
}

/// What to load from a store's pyramid.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LevelChoice {
    /// This level (0 = full resolution); `None`: the finest within `budget`.
    pub level: Option<usize>,
    /// Bytes the loaded level may take in memory, [`memory_estimate`] of its dims.
    pub budget: Option<u64>,
}

/// Levels read from a multiscale's `datasets`, at most (a pyramid halving
/// each time reaches one voxel from 2³¹ in 31 levels).
pub const MAX_LEVELS: usize = 32;

/// Bytes of memory a volume of `dims` may take once loaded and prepared
/// for rendering: 5 bytes a voxel, the most measured below (`bench`, which
/// keeps more than a single `render`), rounded up.
///
/// Measured peak RSS (AMD EPYC, 2 threads, 2026-12-22), against the
/// estimate: `brickcast render STORE` of an OME-Zarr store of the 384³
/// phantom peaks at 147 MiB (2.7 bytes a voxel) at level 0 and 38 MiB at
/// level 1, 192³ (estimates 270 and 34); `brickcast bench STORE --frames 4`
/// at 148 and 42 MiB; `brickcast bench --phantom-size N,N,N --frames 4`
/// (the phantom is built in memory first) at 72 MiB for 256³ and 224 MiB
/// for 384³ (4.2–4.5 bytes a voxel; estimates 80 and 270).
///
/// Not in the estimate: the process's fixed ~8 MiB (why the 192³ level
/// exceeds it), and what a load holds transiently: one slab
/// ([`SLAB_BYTES`]) and the chunks it decodes. So a budget is a target for
/// the volume, not a hard ceiling on the process; `info` and `convert`
/// need about 2 bytes a voxel and stay well under it.
pub fn memory_estimate(dims: [usize; 3]) -> u64 {
    dims.iter().fold(5u64, |b, &d| b.saturating_mul(d as u64))
}

/// Loads one level of the store's first multiscale image (see the module
/// doc): level 0, or the one `choice` picks.
pub fn load(path: &Path, choice: LevelChoice) -> Result<Loaded, Error> {
    let store = open_store(path)?;
    let (group, root) = find_image(path, &store)?;
    let attrs = group.as_ref().map(|g| g.attributes().clone()).unwrap_or_default();
    let mut notes = Vec::new();
    let image = match meta::multiscales(&attrs) {
        Some((version, list)) => Some(meta::image(version, list).map_err(|e| Error::invalid(path, format!("OME-Zarr metadata: {e}")))?),
        None => None,
    };
    let (src, level, array_path) = match &image {
        Some(img) => pick_level(path, &store, &root, img, choice, &mut notes)?,
        None => {
            let array = Array::open(store.clone(), &root).map_err(|e| open_error(path, &root, e))?;
            let axes = plain_axes(path, &array)?;
            let src = source(path, array, &axes, &root)?;
            check_choice(path, choice, src.dims)?;
            (src, 0, root.clone())
        }
    };
    let mut geometry = Geometry::default();
    if let Some(img) = &image {
        notes.insert(
            0,
            format!(
                "OME-Zarr {} image, level {level} ('{array_path}') of {}",
                img.version,
                img.levels.len()
            ),
        );
        geometry = ngff_geometry(path, img, level, &src, &mut notes)?;
    } else {
        notes.push(format!("a plain Zarr array ('{array_path}') without OME metadata: unit spacing"));
    }
    // A coarser level's voxel 0 sits elsewhere than level 0's, which brickcast's origin names.
    let shift = match &image {
        Some(img) if level > 0 => {
            let g0 = ngff_geometry(path, img, 0, &src, &mut Vec::new())?;
            [0, 1, 2].map(|c| geometry.origin[c] - g0.origin[c])
        }
        _ => [0.0; 3],
    };
    let oriented = brickcast_orientation(path, &attrs, shift, &mut geometry)?;
    notes.push(match oriented {
        true => "orientation: direction and origin from brickcast's attributes (the store was written by brickcast)".into(),
        false => "orientation: none in the store (OME-Zarr has none before NGFF 0.6): identity direction, x → L, y → P, z → S".into(),
    });
    let volume = read_volume(path, &src, geometry)?;
    let chunk = src
        .array
        .chunk_shape(&vec![0; src.array.dimensionality()])
        .map(|c| c.iter().map(|v| v.get()).collect::<Vec<_>>());
    if let Ok(c) = chunk {
        notes.push(format!("chunks {c:?} (array axes), data type {}", src.array.data_type()));
    }
    Ok(Loaded {
        volume,
        info: SourceInfo {
            format: "ome-zarr".into(),
            dtype: src.dtype.name().into(),
            modality: attr_str(&attrs, "modality"),
            description: attr_str(&attrs, "description"),
            has_patient_orientation: oriented,
            notes,
        },
    })
}

/// Opens the level `choice` asks for and lists the levels in the notes.
/// Only the levels needed are required to be readable: an explicit level
/// alone; for a budget, the finest (most voxels) that fits, trying others
/// when one cannot be opened. The others are listed as found.
fn pick_level(
    path: &Path,
    store: &Store,
    root: &str,
    img: &meta::Image,
    choice: LevelChoice,
    notes: &mut Vec<String>,
) -> Result<(Source, usize, String), Error> {
    let n = img.levels.len().min(MAX_LEVELS);
    if img.levels.len() > MAX_LEVELS {
        notes.push(format!(
            "{} levels in the multiscale: only the first {MAX_LEVELS} are read",
            img.levels.len()
        ));
    }
    if let Some(l) = choice.level.filter(|&l| l >= n) {
        return Err(Error::invalid(
            path,
            format!("level {l} requested, but the store has levels 0 to {}", n - 1),
        ));
    }
    // Metadata only: a level's array is opened, its voxels are not read.
    let open = |l: usize| -> Result<(Source, String), Error> {
        let lv = &img.levels[l];
        if let Some(e) = &lv.error {
            return Err(Error::invalid(path, format!("OME-Zarr metadata: {e}")));
        }
        let p = join(root, &lv.path);
        let array = Array::open(store.clone(), &p).map_err(|e| open_error(path, &p, e))?;
        Ok((source(path, array, &img.axes, &p)?, p))
    };
    let levels: Vec<Result<(Source, String), Error>> = (0..n).map(open).collect();
    let listed: Vec<String> = levels
        .iter()
        .enumerate()
        .map(|(l, r)| match r {
            Ok((s, _)) => format!(
                "{l}: {}×{}×{} ({})",
                s.dims[0],
                s.dims[1],
                s.dims[2],
                approx_bytes(memory_estimate(s.dims))
            ),
            Err(_) => format!("{l}: unreadable"),
        })
        .collect();
    notes.push(format!("levels (memory to render): {}", listed.join(", ")));
    let voxels = |d: [usize; 3]| d.iter().map(|&v| v as u128).product::<u128>();
    let l = match (choice.level, choice.budget) {
        (Some(want), _) => want,
        (None, None) => 0,
        (None, Some(budget)) => {
            let fits = levels.iter().enumerate().filter_map(|(l, r)| match r {
                Ok((s, _)) if memory_estimate(s.dims) <= budget => Some((l, voxels(s.dims))),
                _ => None,
            });
            match fits.max_by_key(|&(_, v)| v) {
                Some((l, _)) => l,
                None => return Err(over_budget(path, &levels, budget)),
            }
        }
    };
    let (src, p) = levels.into_iter().nth(l).expect("l < n")?;
    check_choice(path, LevelChoice { level: None, ..choice }, src.dims)?;
    if l > 0 && choice.level.is_none() {
        notes.push(format!(
            "level {l} is the finest within the memory budget of {}",
            approx_bytes(choice.budget.unwrap_or(0))
        ));
    }
    Ok((src, l, p))
}

/// No level fits `budget`: the error names the smallest readable one (or
/// the first level's error when none is readable).
fn over_budget(path: &Path, levels: &[Result<(Source, String), Error>], budget: u64) -> Error {
    let smallest = levels
        .iter()
        .enumerate()
        .filter_map(|(l, r)| r.as_ref().ok().map(|(s, _)| (l, s.dims)))
        .min_by_key(|(_, d)| memory_estimate(*d));
    match smallest {
        Some((l, d)) => Error::invalid(
            path,
            format!(
                "even the coarsest level ({l}: {}×{}×{}) needs {} to render, more than the memory budget of {}",
                d[0],
                d[1],
                d[2],
                approx_bytes(memory_estimate(d)),
                approx_bytes(budget)
            ),
        ),
        None => match levels.iter().find_map(|r| r.as_ref().err()) {
            Some(e) => Error::invalid(path, format!("no level can be read: {e}")),
            None => Error::invalid(path, "the multiscale has no levels"),
        },
    }
}

/// A level above 0 of a single-level image, or a level over the budget, is refused.
fn check_choice(path: &Path, choice: LevelChoice, d: [usize; 3]) -> Result<(), Error> {
    if let Some(l) = choice.level.filter(|&l| l > 0) {
        return Err(Error::invalid(
            path,
            format!("level {l} requested, but the store holds a single level (0)"),
        ));
    }
    match choice.budget {
        Some(b) if memory_estimate(d) > b => Err(Error::invalid(
            path,
            format!(
                "the volume ({}×{}×{}) needs {} to render, more than the memory budget of {}",
                d[0],
                d[1],
                d[2],
                approx_bytes(memory_estimate(d)),
                approx_bytes(b)
            ),
        )),
        _ => Ok(()),
    }
}

/// Whether `path` names a store over HTTP(S) rather than a local path
/// (the scheme in any case).
pub fn is_url(path: &Path) -> bool {
    let s = path.to_string_lossy();
    let scheme = s.get(..8).unwrap_or(&s).to_ascii_lowercase();
    scheme.starts_with("http://") || scheme.starts_with("https://")
}

/// The store at a local directory or an `http(s)://` URL ([`http`]).
fn open_store(path: &Path) -> Result<Store, Error> {
    if is_url(path) {
        return Ok(Arc::new(http::HttpStore::new(&path.to_string_lossy())));
    }
    let fs = FilesystemStore::new(path).map_err(|e| Error::invalid(path, format!("not a Zarr store: {e}")))?;
    Ok(Arc::new(fs))
}

/// The group holding the image and its path: the root, or `0/` under a
/// bioformats2raw layout. `None` when the root is an array, not a group.
fn find_image(path: &Path, store: &Store) -> Result<(Option<Group<Storage>>, String), Error> {
    let root = match Group::open(store.clone(), "/") {
        Ok(g) => g,
        Err(e) => {
            // A bare array at the root is a plain Zarr array.
            if Array::open(store.clone(), "/").is_ok() {
                return Ok((None, "/".into()));
            }
            return Err(Error::invalid(
                path,
                format!("no Zarr group or array metadata at the store's root: {e}"),
            ));
        }
    };
    if meta::multiscales(root.attributes()).is_none() && root.attributes().contains_key("bioformats2raw.layout") {
        if let Ok(g) = Group::open(store.clone(), "/0") {
            return Ok((Some(g), "/0".into()));
        }
    }
    Ok((Some(root), "/".into()))
}

fn join(root: &str, rel: &str) -> String {
    let rel = rel.trim_matches('/');
    if root == "/" {
        format!("/{rel}")
    } else {
        format!("{}/{rel}", root.trim_end_matches('/'))
    }
}

fn open_error(path: &Path, array: &str, e: zarrs::array::ArrayCreateError) -> Error {
    use zarrs::array::ArrayCreateError as E;
    let msg = format!("Zarr array '{array}': {e}");
    match e {
        E::DataTypeCreateError(_) | E::CodecsCreateError(_) | E::StorageTransformersCreateError(_) => Error::unsupported(path, msg),
        _ => Error::invalid(path, msg),
    }
}

/// Axes of a plain array: its dimension names, else z, y, x.
fn plain_axes(path: &Path, array: &Array<Storage>) -> Result<Vec<meta::Axis>, Error> {
    let n = array.dimensionality();
    if n != 3 {
        return Err(Error::unsupported(
            path,
            format!("a Zarr array of {n} dimensions without OME metadata (brickcast reads 3D)"),
        ));
    }
    let names: Vec<String> = match array.dimension_names() {
        Some(d) => d
            .iter()
            .zip(["z", "y", "x"])
            .map(|(n, def)| n.as_ref().map(|s| s.to_string()).unwrap_or(def.into()))
            .collect(),
        None => vec!["z".into(), "y".into(), "x".into()],
    };
    Ok(names
        .into_iter()
        .map(|name| meta::Axis {
            kind: Some("space".into()),
            name,
            unit: None,
        })
        .collect())
}

/// Checks the array against the axes and picks i, j, k.
fn source(path: &Path, array: Array<Storage>, axes: &[meta::Axis], array_path: &str) -> Result<Source, Error> {
    let shape = array.shape().to_vec();
    if shape.len() != axes.len() {
        return Err(Error::invalid(
            path,
            format!(
                "array '{array_path}' has {} dimensions but the metadata names {} axes",
                shape.len(),
                axes.len()
            ),
        ));
    }
    let space: Vec<usize> = (0..axes.len()).filter(|&a| axes[a].is_space()).collect();
    if space.len() != 3 {
        return Err(Error::unsupported(
            path,
            format!("{} spatial axes (brickcast reads 3D volumes)", space.len()),
        ));
    }
    for (a, axis) in axes.iter().enumerate() {
        if !axis.is_space() && shape[a] != 1 {
            let kind = axis.kind.as_deref().unwrap_or("non-spatial");
            return Err(Error::unsupported(
                path,
                format!(
                    "axis '{}' ({kind}) has {} entries: brickcast reads one volume (one time point, one channel)",
                    axis.name, shape[a]
                ),
            ));
        }
    }
    // i, j, k by name when the axes are x, y, z; else the array order, fastest first.
    let by_name = ["x", "y", "z"].map(|n| space.iter().copied().find(|&a| axes[a].name == n));
    let spatial = match by_name {
        [Some(i), Some(j), Some(k)] => [i, j, k],
        _ => [space[2], space[1], space[0]],
    };
    let too_big = |s: u64| usize::try_from(s).unwrap_or(usize::MAX);
    let dims = spatial.map(|a| too_big(shape[a]));
    check_dims(dims).map_err(|e| Error::new(path, ErrorKind::Volume(e)))?;
    let dtype = dtype_of(array.data_type()).ok_or_else(|| {
        Error::unsupported(
            path,
            format!(
                "data type {} (brickcast reads uint8, int8, uint16, int16, uint32, int32, float32, float64)",
                array.data_type()
            ),
        )
    })?;
    check_chunks(path, &array, dtype)?;
    Ok(Source {
        array,
        spatial,
        dims,
        dtype,
    })
}

fn dtype_of(d: &DataType) -> Option<DType> {
    let table = [
        (data_type::uint8(), DType::U8),
        (data_type::int8(), DType::I8),
        (data_type::uint16(), DType::U16),
        (data_type::int16(), DType::I16),
        (data_type::uint32(), DType::U32),
        (data_type::int32(), DType::I32),
        (data_type::float32(), DType::F32),
        (data_type::float64(), DType::F64),
    ];
    table.into_iter().find(|(z, _)| z == d).map(|(_, t)| t)
}

/// A chunk is decoded whole: its decoded size must be sane before any is.
fn check_chunks(path: &Path, array: &Array<Storage>, dtype: DType) -> Result<(), Error> {
    let zero = vec![0; array.dimensionality()];
    let shape = array
        .chunk_shape(&zero)
        .map_err(|e| Error::invalid(path, format!("chunk grid: {e}")))?;
    let bytes = shape
        .iter()
        .try_fold(dtype.size() as u64, |acc, c| acc.checked_mul(c.get()))
        .filter(|&b| b <= MAX_CHUNK_BYTES);
    if bytes.is_none() {
        let c: Vec<u64> = shape.iter().map(|c| c.get()).collect();
        return Err(Error::invalid(
            path,
            format!("chunk shape {c:?} of {dtype} is larger than {} MiB decoded", MAX_CHUNK_BYTES >> 20),
        ));
    }
    Ok(())
}

/// Spacing and origin (mm) of `level` from the multiscale's transformations.
fn ngff_geometry(path: &Path, img: &meta::Image, level: usize, src: &Source, notes: &mut Vec<String>) -> Result<Geometry, Error> {
    let lv = &img.levels[level];
    let mut spacing = [1.0; 3];
    let mut origin = [0.0; 3];
    for (c, &a) in src.spatial.iter().enumerate() {
        let axis = &img.axes[a];
        let mm = match axis.unit.as_deref() {
            None => {
                notes.push(format!("axis '{}' has no unit: taken as millimetres", axis.name));
                1.0
            }
            Some(u) => meta::mm_per_unit(u)
                .ok_or_else(|| Error::unsupported(path, format!("unit '{u}' of axis '{}' is not a length NGFF names", axis.name)))?,
        };
        spacing[c] = lv.scale[a] * mm;
        origin[c] = lv.translation[a] * mm;
    }
    let g = Geometry {
        spacing,
        origin,
        direction: Mat3::IDENTITY,
    };
    g.validate().map_err(|e| Error::new(path, ErrorKind::Volume(e)))?;
    Ok(g)
}

/// Direction and origin from brickcast's attributes; false when absent.
/// The attributes' origin is level 0's voxel 0; `shift` (mm, along the
/// volume's own axes) moves it to the loaded level's.
fn brickcast_orientation(path: &Path, attrs: &Map<String, Value>, shift: [f64; 3], g: &mut Geometry) -> Result<bool, Error> {
    let Some(b) = attrs.get(ATTRIBUTES_KEY) else {
        return Ok(false);
    };
    let bad = |e: String| Error::invalid(path, format!("brickcast attributes: {e}"));
    let origin = meta::numbers(b.get("origin"), 3).map_err(|e| bad(format!("'origin': {e}")))?;
    let rows = b
        .get("direction")
        .and_then(Value::as_array)
        .filter(|r| r.len() == 3)
        .ok_or_else(|| bad("'direction' is not 3 rows".into()))?;
    let mut m = [[0.0; 3]; 3];
    for (r, row) in rows.iter().enumerate() {
        let v = meta::numbers(Some(row), 3).map_err(|e| bad(format!("'direction': {e}")))?;
        m[r].copy_from_slice(&v);
    }
    let cols = [0, 1, 2].map(|c| Vec3::new(m[0][c], m[1][c], m[2][c]));
    let moved: [f64; 3] = [0, 1, 2].map(|r| origin[r] + (0..3).map(|c| m[r][c] * shift[c]).sum::<f64>());
    let candidate = Geometry {
        spacing: g.spacing,
        origin: moved,
        direction: Mat3::from_cols(cols[0], cols[1], cols[2]),
    };
    candidate.validate().map_err(|e| bad(e.to_string()))?;
    *g = candidate;
    Ok(true)
}

fn attr_str(attrs: &Map<String, Value>, key: &str) -> Option<String> {
    attrs.get(ATTRIBUTES_KEY)?.get(key)?.as_str().map(str::to_string)
}

/// Streams the voxels slab by slab through the shared decoder.
fn read_volume(path: &Path, src: &Source, geometry: Geometry) -> Result<brickcast_core::Volume, Error> {
    let endian = if cfg!(target_endian = "big") { Endian::Big } else { Endian::Little };
    let n = check_dims(src.dims).map_err(|e| Error::new(path, ErrorKind::Volume(e)))?;
    stream::decode(src.dtype, endian, src.dims, geometry, Values::Plain, n, &mut |sink| {
        read_pass(path, src, sink)
    })
    .map_err(|e| e.at(path))
}

/// One pass over the samples, i fastest, in slabs of whole k-slices.
fn read_pass(path: &Path, src: &Source, sink: &mut Sink<'_>) -> Result<(), Error> {
    let [ni, nj, nk] = src.dims;
    let size = src.dtype.size() as u64;
    let slice_bytes = (ni * nj) as u64 * size;
    let zero = vec![0; src.array.dimensionality()];
    let chunk_k = src.array.chunk_shape(&zero).map(|c| c[src.spatial[2]].get()).unwrap_or(1);
    let thick = chunk_k.min((SLAB_BYTES / slice_bytes).max(1)).max(1) as usize;
    let ndim = src.array.dimensionality();
    let mut out = Vec::new();
    for k0 in (0..nk).step_by(thick) {
        let k1 = (k0 + thick).min(nk);
        let ranges: Vec<std::ops::Range<u64>> = (0..ndim)
            .map(|a| match src.spatial.iter().position(|&s| s == a) {
                Some(0) => 0..ni as u64,
                Some(1) => 0..nj as u64,
                Some(_) => k0 as u64..k1 as u64,
                None => 0..1,
            })
            .collect();
        let subset = ArraySubset::new_with_ranges(&ranges);
        let bytes = src
            .array
            .retrieve_array_subset::<ArrayBytes<'static>>(&subset)
            .and_then(|b| b.into_fixed().map_err(|e| zarrs::array::ArrayError::Other(e.to_string())))
            .map_err(|e| Error::invalid(path, format!("reading slices {k0}..{k1}: {e}")))?;
        let shape: Vec<usize> = ranges.iter().map(|r| (r.end - r.start) as usize).collect();
        if in_order(&src.spatial) {
            stream::feed(&bytes, sink);
        } else {
            permute(&bytes, &shape, src.spatial, size as usize, &mut out);
            stream::feed(&out, sink);
        }
    }
    Ok(())
}

/// Whether C order over the array axes already is k, j, i (i fastest).
fn in_order(spatial: &[usize; 3]) -> bool {
    spatial[2] < spatial[1] && spatial[1] < spatial[0]
}

/// Reorders a C-order block of `shape` (array axes) into k, j, i order.
fn permute(bytes: &[u8], shape: &[usize], spatial: [usize; 3], size: usize, out: &mut Vec<u8>) {
    let mut stride = vec![0usize; shape.len()];
    let mut s = size;
    for a in (0..shape.len()).rev() {
        stride[a] = s;
        s *= shape[a];
    }
    let [si, sj, sk] = spatial.map(|a| stride[a]);
    let [ni, nj, nk] = spatial.map(|a| shape[a]);
    out.clear();
    out.reserve(bytes.len());
    for k in 0..nk {
        for j in 0..nj {
            for i in 0..ni {
                let at = i * si + j * sj + k * sk;
                out.extend_from_slice(&bytes[at..at + size]);
            }
        }
    }
}
