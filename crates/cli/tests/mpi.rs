//! `mpirun -np N brickcast render` against the single-process image
//! (feature `mpi`; needs Open MPI's `mpirun` on the PATH):
//! `cargo test --release -p brickcast-cli --features mpi --test mpi`.
//!
//! Bounds, from `brickcast_core::sortlast`: MIP and MinIP identical; one
//! 8-bit level of rounding without early termination (the average: one
//! table step, within a level on these transfer functions); with early
//! termination at θ = 0.99 and the default lighting, 0.013 of full scale
//! plus a level of rounding: 4 levels.
#![cfg(feature = "mpi")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_brickcast");

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("brickcast-mpi-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// `brickcast ARGS` in one process, or under `mpirun -np n`.
fn run(n: usize, args: &[&str]) -> Output {
    let mut c = if n == 0 {
        Command::new(BIN)
    } else {
        let mut c = Command::new("timeout");
        c.args(["300", "mpirun", "--oversubscribe", "-np", &n.to_string(), BIN]);
        c
    };
    c.args(args)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .output()
        .expect("mpirun (Open MPI) on the PATH")
}

fn rgba(path: &Path) -> Vec<u8> {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    buf
}

/// Renders `args` in one process and on 1–4 ranks; the largest 8-bit
/// difference to the single-process image for each rank count.
fn compare(name: &str, args: &[&str]) -> Vec<u8> {
    let one = tmp(&format!("{name}-single.png"));
    let mut a: Vec<&str> = vec!["render", "--force"];
    a.extend_from_slice(args);
    let o = run(0, &[&a[..], &["-o", one.to_str().unwrap()]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let want = rgba(&one);
    (1..=4)
        .map(|n| {
            let out = tmp(&format!("{name}-{n}.png"));
            let o = run(n, &[&a[..], &["-o", out.to_str().unwrap()]].concat());
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(o.status.success(), "{name} on {n} ranks: {err}");
            if n > 1 {
                assert!(err.contains(&format!("on {n} ranks")) && err.contains("rank 1: render"), "{err}");
            }
            let got = rgba(&out);
            assert_eq!(got.len(), want.len());
            got.iter().zip(&want).map(|(g, w)| g.abs_diff(*w)).max().unwrap()
        })
        .collect()
}

const PHANTOM: [&str; 4] = ["--phantom-size", "72,64,80", "--size", "96x80"];

#[test]
fn every_rank_count_renders_the_single_process_image() {
    let views: [&[&str]; 3] = [
        &["--azimuth", "30", "--elevation", "20"],
        &["--projection", "perspective", "--azimuth", "-60", "--elevation", "10"],
        // The eye inside the volume.
        &["--projection", "perspective", "--dolly", "3", "--azimuth", "15"],
    ];
    for (v, view) in views.iter().enumerate() {
        for (mode, bound) in [("mip", 0), ("minip", 0), ("average", 1)] {
            let d = compare(&format!("{mode}-{v}"), &[&PHANTOM[..], view, &["--mode", mode]].concat());
            assert!(d.iter().all(|&x| x <= bound), "{mode}, view {v}: differences {d:?}");
        }
        let d = compare(
            &format!("noert-{v}"),
            &[&PHANTOM[..], view, &["--preset", "soft-tissue", "--ert", "1"]].concat(),
        );
        assert!(d.iter().all(|&x| x <= 1), "composite without ERT, view {v}: {d:?}");
        let d = compare(&format!("ert-{v}"), &[&PHANTOM[..], view, &["--preset", "bone"]].concat());
        assert!(d.iter().all(|&x| x <= 4), "composite with ERT, view {v}: {d:?}");
        // Pre-integrated segments: each is its back sample's part's, the last half step the last part's.
        let high = [&PHANTOM[..], view, &["--preset", "bone", "--quality", "high"]].concat();
        let d = compare(&format!("high-{v}"), &high);
        assert!(d.iter().all(|&x| x <= 4), "--quality high with ERT, view {v}: {d:?}");
    }
}

#[test]
fn real_ct_renders_the_single_process_image() {
    let lidc = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/lidc-idri-0001");
    if !lidc.is_dir() {
        eprintln!("skipped: {} missing (scripts/fetch-sample-data.sh)", lidc.display());
        return;
    }
    let ct = lidc.to_str().unwrap();
    for (name, extra) in [
        ("lidc-bone", &["--preset", "bone"][..]),
        ("lidc-soft", &["--preset", "soft-tissue", "--ert", "1"]),
        ("lidc-mip", &["--mode", "mip"]),
    ] {
        let d = compare(name, &[&[ct, "--size", "128x128", "--azimuth", "40"][..], extra].concat());
        let bound = if name == "lidc-bone" {
            4
        } else if name == "lidc-mip" {
            0
        } else {
            1
        };
        assert!(d.iter().all(|&x| x <= bound), "{name}: differences {d:?}");
    }
}

#[test]
fn a_failure_on_any_rank_stops_every_rank_with_its_name() {
    // Every rank fails to load.
    let o = run(3, &["render", "/nonexistent/ct.nrrd", "-o", tmp("x.png").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("load failed on rank 0, 1, 2 of 3"), "{err}");
    assert!(err.contains("rank 2: load:") && err.contains("/nonexistent/ct.nrrd"), "{err}");
    // Only rank 0 fails (it alone checks the output path): the others must not wait for it.
    let o = run(3, &["render", "--phantom-size", "24,24,24", "-o", tmp("x.jpg").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("load failed on rank 0 of 3"), "{err}");
    assert!(err.contains("rank 0: load:"), "{err}");
}

#[test]
fn bench_reports_every_rank_s_times_bytes_and_peak_memory() {
    let o = run(
        2,
        &["bench", "--phantom-size", "48,40,56", "--size", "64x48", "--frames", "2", "--json"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let out = String::from_utf8_lossy(&o.stdout);
    let report: serde_json::Value = serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"));
    assert_eq!(report["ranks"], 2);
    let ranks = report["per_rank"].as_array().expect("per_rank");
    assert_eq!(ranks.len(), 2);
    for r in ranks {
        for k in ["render_ms", "composite_ms", "bytes_sent", "peak_rss_mib"] {
            assert!(r[k].as_f64().is_some_and(|v| v >= 0.0), "{k} in {r}");
        }
        assert!(r["peak_rss_mib"].as_f64().unwrap() > 1.0, "{r}");
    }
}
