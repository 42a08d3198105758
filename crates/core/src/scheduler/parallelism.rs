//! How many threads render and how they map to cores (paper §4: `count_physical`
//! × `count_logical`).

/// How many threads render, and how they map to cores. Only
/// [`Self::new`] and [`Self::detect`] make one, so `cores` is in
/// `1..=`[`Self::MAX_CORES`] and `smt` in `1..=`[`Self::MAX_SMT`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Parallelism {
    /// Physical cores used (blocks of a list are shared among them).
    cores: usize,
    /// Threads per core that process one block together (SMT).
    smt: usize,
}

/// Errors in thread settings.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ParallelError {
    #[error("threads must be 1..={max}, got {0}", max = Parallelism::MAX_CORES)]
    BadThreads(usize),
    #[error("smt must be 1..={max}, got {0}", max = Parallelism::MAX_SMT)]
    BadSmt(usize),
    #[error("could not start the thread pool: {0}")]
    Pool(String),
}

impl Parallelism {
    /// Most cores a renderer uses.
    pub const MAX_CORES: usize = 256;
    /// Most threads per core.
    pub const MAX_SMT: usize = 8;

    /// Detected physical cores, with the detected threads per core;
    /// `BRICKCAST_THREADS` and `BRICKCAST_SMT` override them (the test
    /// suite runs at 1, 2 and 4 threads this way). Invalid values are
    /// ignored; detected values are clamped into the valid range.
    pub fn detect() -> Self {
        let t = Topology::detect();
        let env = |name: &str| std::env::var(name).ok().and_then(|v| v.trim().parse::<usize>().ok());
        let cores = env("BRICKCAST_THREADS")
            .filter(|n| (1..=Self::MAX_CORES).contains(n))
            .unwrap_or(t.physical.clamp(1, Self::MAX_CORES));
        let smt = env("BRICKCAST_SMT")
            .filter(|n| (1..=Self::MAX_SMT).contains(n))
            .unwrap_or((t.logical / t.physical.max(1)).clamp(1, Self::MAX_SMT));
        Parallelism { cores, smt }
    }

    /// `cores` physical cores with `smt` threads each.
    pub fn new(cores: usize, smt: usize) -> Result<Self, ParallelError> {
        if !(1..=Self::MAX_CORES).contains(&cores) {
            return Err(ParallelError::BadThreads(cores));
        }
        if !(1..=Self::MAX_SMT).contains(&smt) {
            return Err(ParallelError::BadSmt(smt));
        }
        Ok(Parallelism { cores, smt })
    }

    /// Physical cores used.
    pub fn cores(&self) -> usize {
        self.cores
    }
    /// Threads per core.
    pub fn smt(&self) -> usize {
        self.smt
    }
    /// All threads: `cores × smt`.
    pub fn workers(&self) -> usize {
        self.cores * self.smt
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_valid_thread_layouts_can_be_built() {
        assert_eq!(Parallelism::new(0, 1), Err(ParallelError::BadThreads(0)));
        assert_eq!(Parallelism::new(257, 1), Err(ParallelError::BadThreads(257)));
        assert_eq!(Parallelism::new(2, 0), Err(ParallelError::BadSmt(0)));
        assert_eq!(Parallelism::new(2, 9), Err(ParallelError::BadSmt(9)));
        let p = Parallelism::new(3, 2).unwrap();
        assert_eq!((p.cores(), p.smt(), p.workers()), (3, 2, 6));
        let d = Parallelism::detect();
        assert!(Parallelism::new(d.cores(), d.smt()).is_ok());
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
