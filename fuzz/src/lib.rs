//! Shared harness for the fuzz targets in `fuzz_targets/` (run them with
//! `fuzz/run.sh`).
//!
//! The loaders take paths, so each target writes the fuzz input (or files
//! derived from it) into a per-process scratch folder and calls
//! [`brickcast_io::load`], as `brickcast render FILE` does. [`check`] then
//! asserts what every load must satisfy: it returns (never panics), an error
//! names a file and a problem, and a volume it returns is one the renderer
//! can trust without further checks. "Never allocates absurdly" is enforced
//! by libFuzzer itself (`-malloc_limit_mb`, `-rss_limit_mb` in `run.sh`).

use std::collections::HashSet;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

use brickcast_io::{Error, LoadOptions, Loaded};

/// The scratch folder of this process: `$BRICKCAST_FUZZ_TMP/<pid>` when
/// `run.sh` sets that variable (it removes the folder afterwards), else
/// under `/dev/shm` (memory, no disk wear) or the system temp folder.
pub fn scratch() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let base = match std::env::var_os("BRICKCAST_FUZZ_TMP") {
            Some(b) => PathBuf::from(b),
            None => {
                let base = Some(PathBuf::from("/dev/shm"))
                    .filter(|p| p.is_dir())
                    .unwrap_or_else(std::env::temp_dir);
                remove_stale(&base);
                base
            }
        };
        let dir = base.join(format!("brickcast-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("create the fuzz scratch folder");
        dir
    })
}

/// Removes the scratch folders of earlier runs whose process is gone
/// (libFuzzer ends with `exit`, so a run outside `run.sh` cannot clean up
/// after itself).
fn remove_stale(base: &Path) {
    let Ok(entries) = std::fs::read_dir(base) else { return };
    for e in entries.flatten() {
        let name = e.file_name();
        let pid = name.to_str().and_then(|n| n.strip_prefix("brickcast-fuzz-"));
        if pid.is_some_and(|p| p.parse::<u32>().is_ok() && !Path::new("/proc").join(p).exists()) {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// A fresh, empty folder `name` inside [`scratch`] (emptied on every call,
/// so nothing from the previous input is left in it).
pub fn fresh_dir(name: &str) -> PathBuf {
    let d = scratch().join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create a fuzz input folder");
    d
}

/// Writes `bytes` to `dir/name` and returns the path.
pub fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).expect("write a fuzz input file");
    p
}

/// `brickcast_io::load(path)` with default options, then [`check`].
pub fn load_and_check(path: &Path) {
    check(brickcast_io::load(path, &LoadOptions::default()));
}

/// The invariants of a load's result (see the module doc). With
/// `BRICKCAST_FUZZ_VERBOSE` set, also prints the result (to check that the
/// seeds load: `BRICKCAST_FUZZ_VERBOSE=1 fuzz/run.sh --check`).
pub fn check(result: Result<Loaded, Error>) {
    static VERBOSE: OnceLock<bool> = OnceLock::new();
    if *VERBOSE.get_or_init(|| std::env::var_os("BRICKCAST_FUZZ_VERBOSE").is_some()) {
        match &result {
            Ok(l) => eprintln!(
                "brickcast-fuzz: ok: {} {:?} {}",
                l.info.format,
                l.volume.dims(),
                l.info.notes.join("; ")
            ),
            Err(e) => eprintln!("brickcast-fuzz: error: {e}"),
        }
    }
    match result {
        Ok(loaded) => {
            let v = &loaded.volume;
            let [x, y, z] = v.dims();
            assert!(x >= 2 && y >= 2 && z >= 2, "a loaded volume has dims {:?}", v.dims());
            assert_eq!(v.data().len(), x * y * z, "volume data length vs dims {:?}", v.dims());
            let m = v.mapping();
            assert!(m.scale.is_finite() && m.scale != 0.0 && m.offset.is_finite(), "mapping {m:?}");
            let (lo, hi) = v.value_range();
            assert!(lo.is_finite() && hi.is_finite() && lo <= hi, "value range {lo}..{hi}");
            let g = v.geometry();
            assert!(g.validate().is_ok(), "a loaded volume has an invalid geometry {g:?}");
            // The renderer inverts world_from_voxel (Geometry::voxel_from_world
            // expects it to exist for a validated geometry).
            assert!(
                g.world_from_voxel().inverse().is_some(),
                "a loaded volume's world_from_voxel is not invertible: {g:?}"
            );
            assert!(!loaded.info.format.is_empty());
        }
        Err(e) => {
            // The message is what the user sees: it must name a file and a problem.
            let msg = e.to_string();
            assert!(!e.path.as_os_str().is_empty(), "an error without a path: {msg}");
            assert!(msg.len() > e.path.as_os_str().len() + 2, "an error without a message: {msg}");
        }
    }
}

/// Loads `path` as a label map (`--labels`: DICOM SEG, `.seg.nrrd`, or a
/// volume of labels) and checks the result: a map whose layers fill its
/// grid and a geometry the label march can invert, or an error naming the
/// file.
pub fn load_labels_and_check(path: &Path) {
    match brickcast_io::labels::load_labels(path, &LoadOptions::default()) {
        Ok(l) => {
            let n: usize = l.map.dims().iter().product();
            assert!(l.map.layers().iter().all(|layer| layer.len() == n), "layers vs dims {:?}", l.map.dims());
            assert!(l.map.geometry().world_from_voxel().inverse().is_some(), "{:?}", l.map.geometry());
            let counts = l.map.counts();
            assert!(counts.keys().all(|v| l.table.get(*v).is_some()), "a voxel label outside the table");
        }
        Err(e) => {
            let msg = e.to_string();
            assert!(!e.path.as_os_str().is_empty(), "an error without a path: {msg}");
            assert!(msg.len() > e.path.as_os_str().len() + 2, "an error without a message: {msg}");
        }
    }
}

/// `bytes` as one gzip member (fast level: the targets compress every input).
pub fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(bytes).expect("gzip into a Vec");
    e.finish().expect("gzip into a Vec")
}

/// `bytes` as a zlib stream.
pub fn zlib(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(bytes).expect("zlib into a Vec");
    e.finish().expect("zlib into a Vec")
}

/// Splits `data` after the first `marker` (header, payload); all header
/// and no payload when the marker is absent.
pub fn split_after<'a>(data: &'a [u8], marker: &[u8]) -> (&'a [u8], &'a [u8]) {
    match data.windows(marker.len()).position(|w| w == marker) {
        Some(i) => data.split_at(i + marker.len()),
        None => (data, &[]),
    }
}

/// Lets panics raised inside the crates whose source paths contain one of
/// `fenced` unwind instead of aborting, and aborts on every other panic (as
/// libFuzzer's own hook does).
///
/// Why: brickcast-io deliberately runs dicom-rs and its codecs under
/// `catch_unwind` (`dicom::shielded`), turning their panics on corrupt data
/// into errors; libFuzzer's hook would abort before that fence is reached
/// and report upstream bugs we cannot fix as crashes of our loader. A panic
/// that escapes the fence still reaches libfuzzer-sys's own `catch_unwind`
/// and aborts, so an unfenced third-party panic is still a crash. Each fenced
/// panic location is printed once.
pub fn fence_panics_in(fenced: &'static [&'static str]) {
    static SEEN: Mutex<Option<HashSet<String>>> = Mutex::new(None);
    // libfuzzer-sys's hook: prints the panic, then aborts.
    let abort_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let location = info.location().map(|l| format!("{}:{}", l.file(), l.line())).unwrap_or_default();
        let upstream = location.contains("/registry/src/") && fenced.iter().any(|c| location.contains(c));
        if !upstream {
            abort_hook(info);
            return;
        }
        let mut seen = SEEN.lock().unwrap_or_else(|e| e.into_inner());
        if seen.get_or_insert_with(HashSet::new).insert(location) {
            eprintln!("note: an upstream panic, left to unwind to brickcast-io's fence (shown once per location): {info}");
        }
    }));
}
