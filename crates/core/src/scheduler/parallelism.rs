//! How many threads render and how they map to cores (paper §4: `count_physical`
//! × `count_logical`).

/// How many threads render, and how they map to cores.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Parallelism {
    /// Physical cores used (blocks of a list are shared among them).
    pub cores: usize,
    /// Threads per core that process one block together (SMT).
    pub smt: usize,
}

/// Errors in thread settings.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ParallelError {
    #[error("threads must be 1..=256, got {0}")]
    BadThreads(usize),
    #[error("smt must be 1..=8, got {0}")]
    BadSmt(usize),
    #[error("could not start the thread pool: {0}")]
    Pool(String),
}

impl Parallelism {
    /// Detected physical cores, with the detected threads per core;
    /// `BRICKCAST_THREADS` and `BRICKCAST_SMT` override them (the test
    /// suite runs at 1, 2 and 4 threads this way). Invalid values are ignored.
    pub fn detect() -> Self {
        let t = Topology::detect();
        let env = |name: &str| std::env::var(name).ok().and_then(|v| v.trim().parse::<usize>().ok());
        let cores = env("BRICKCAST_THREADS").filter(|n| (1..=256).contains(n)).unwrap_or(t.physical);
        let smt = env("BRICKCAST_SMT")
            .filter(|n| (1..=8).contains(n))
            .unwrap_or((t.logical / t.physical).max(1));
        Parallelism { cores, smt }
    }
    pub fn new(cores: usize, smt: usize) -> Result<Self, ParallelError> {
        if !(1..=256).contains(&cores) {
            return Err(ParallelError::BadThreads(cores));
        }
        if !(1..=8).contains(&smt) {
            return Err(ParallelError::BadSmt(smt));
        }
        Ok(Parallelism { cores, smt })
    }
    pub fn workers(&self) -> usize {
        self.cores * self.smt
    }
}

/// CPU topology as the OS reports it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Topology {
    pub physical: usize,
    pub logical: usize,
}

impl Topology {
    /// Logical CPUs from the OS; physical cores from Linux sysfs
    /// (distinct `(package, core_id)` pairs), else assumed equal.
    pub fn detect() -> Self {
        let logical = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
        let physical = sysfs_physical_cores().unwrap_or(logical).clamp(1, logical);
        Topology { physical, logical }
    }
}

fn sysfs_physical_cores() -> Option<usize> {
    let mut seen = std::collections::BTreeSet::new();
    for e in std::fs::read_dir("/sys/devices/system/cpu").ok()?.flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        if !name.starts_with("cpu") || !name[3..].chars().all(|c| c.is_ascii_digit()) || name.len() == 3 {
            continue;
        }
        let t = e.path().join("topology");
        let core = std::fs::read_to_string(t.join("core_id")).ok()?;
        let pkg = std::fs::read_to_string(t.join("physical_package_id")).unwrap_or_default();
        seen.insert((pkg.trim().to_string(), core.trim().to_string()));
    }
    (!seen.is_empty()).then_some(seen.len())
}
