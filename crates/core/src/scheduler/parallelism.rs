//! How many threads render and how they map to cores (paper §4: `count_physical`
//! × `count_logical`).

use std::path::Path;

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
            .unwrap_or(t.smt().clamp(1, Self::MAX_SMT));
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
///
/// This is the one place where core reads anything from the system (the
/// crate does no file I/O otherwise): on Linux the sysfs topology files,
/// elsewhere the OS's own calls through `num_cpus`. It stays here because
/// [`Parallelism::detect`] is the default of every front end (CLI, Python,
/// viewer) and of the core's own tests.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Topology {
    pub physical: usize,
    pub logical: usize,
}

impl Topology {
    /// Logical CPUs from the OS (the CPUs this process may run on); physical
    /// cores from Linux sysfs (distinct `(package, core_id)` pairs: exact on
    /// every architecture), else from `num_cpus::get_physical` (sysctl
    /// `hw.physicalcpu` on macOS, `GetLogicalProcessorInformation` on
    /// Windows, /proc/cpuinfo on a Linux without sysfs), else assumed equal.
    pub fn detect() -> Self {
        let logical = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
        let physical = sysfs_physical_cores(Path::new(SYSFS_CPU)).unwrap_or_else(num_cpus::get_physical);
        Topology::from_counts(logical, physical)
    }

    /// Physical cores clamped to `1..=logical` (a process restricted to
    /// fewer CPUs than the machine has uses at most one core per CPU).
    pub fn from_counts(logical: usize, physical: usize) -> Self {
        let logical = logical.max(1);
        Topology {
            physical: physical.clamp(1, logical),
            logical,
        }
    }

    /// Threads per physical core (1 without SMT).
    pub fn smt(&self) -> usize {
        (self.logical / self.physical.max(1)).max(1)
    }
}

/// Linux's CPU folder in sysfs.
const SYSFS_CPU: &str = "/sys/devices/system/cpu";

/// Distinct `(physical_package_id, core_id)` of the `cpuN` folders under
/// `root`; `None` when there are none or one cannot be read (not Linux, no
/// sysfs in a container).
fn sysfs_physical_cores(root: &Path) -> Option<usize> {
    let mut seen = std::collections::BTreeSet::new();
    for e in std::fs::read_dir(root).ok()?.flatten() {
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

#[cfg(test)]
mod topology_tests {
    use super::*;

    /// A fake sysfs CPU folder: `(cpu, package, core)` per logical CPU.
    fn fake_sysfs(name: &str, cpus: &[(usize, usize, usize)]) -> std::path::PathBuf {
        let root = std::env::temp_dir().join(format!("brickcast-sysfs-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        for &(cpu, pkg, core) in cpus {
            let t = root.join(format!("cpu{cpu}/topology"));
            std::fs::create_dir_all(&t).unwrap();
            std::fs::write(t.join("core_id"), format!("{core}\n")).unwrap();
            std::fs::write(t.join("physical_package_id"), format!("{pkg}\n")).unwrap();
        }
        // Folders that are not CPUs.
        std::fs::create_dir_all(root.join("cpufreq")).unwrap();
        std::fs::create_dir_all(root.join("cpuidle")).unwrap();
        root
    }

    #[test]
    fn sysfs_counts_cores_not_smt_siblings() {
        // 2 cores × 2 SMT threads: 2 physical.
        let r = fake_sysfs("smt", &[(0, 0, 0), (1, 0, 1), (2, 0, 0), (3, 0, 1)]);
        assert_eq!(sysfs_physical_cores(&r), Some(2));
        // Two packages reuse core ids: 4 physical.
        let r2 = fake_sysfs("pkgs", &[(0, 0, 0), (1, 0, 1), (2, 1, 0), (3, 1, 1)]);
        assert_eq!(sysfs_physical_cores(&r2), Some(4));
        // A CPU without topology makes the answer unknown (the fallback decides).
        std::fs::create_dir_all(r2.join("cpu4")).unwrap();
        assert_eq!(sysfs_physical_cores(&r2), None);
        assert_eq!(sysfs_physical_cores(&r.join("no-such-folder")), None);
        for d in [r, r2] {
            std::fs::remove_dir_all(d).unwrap();
        }
    }

    #[test]
    fn topology_gives_smt_as_logical_per_physical() {
        assert_eq!(Topology::from_counts(8, 4).smt(), 2);
        assert_eq!(Topology::from_counts(2, 2).smt(), 1);
        // Restricted to 2 CPUs of a 64-core machine: 2 cores, no SMT.
        assert_eq!(Topology::from_counts(2, 64), Topology { physical: 2, logical: 2 });
        assert_eq!(Topology::from_counts(0, 0), Topology { physical: 1, logical: 1 });
        let t = Topology::detect();
        assert!(t.physical >= 1 && t.physical <= t.logical, "{t:?}");
    }
}
