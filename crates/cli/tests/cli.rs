//! The `brickcast` binary end to end: the default render, info --json, and
//! bad input — each bad input a clear one-line error and a non-zero exit,
//! never a panic.

use std::path::PathBuf;
use std::process::{Command, Output};

mod movie;

fn brickcast(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_brickcast"))
        .args(args)
        .output()
        .expect("run brickcast")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("brickcast-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// Fails unless the command exited non-zero with an error that mentions
/// every `needle`, without a panic.
fn assert_clean_error(o: &Output, needles: &[&str]) {
    let e = stderr(o);
    assert!(!o.status.success(), "expected failure, got success; stderr: {e}");
    assert!(!e.contains("panicked"), "panic: {e}");
    for n in needles {
        assert!(e.to_lowercase().contains(&n.to_lowercase()), "error should mention '{n}': {e}");
    }
}

#[test]
fn default_render_writes_a_png() {
    let out = tmp("default.png");
    let o = brickcast(&[
        "render",
        "--phantom-size",
        "64,64,64",
        "--size",
        "96x80",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    // No temporary file of this output is left next to it (other tests
    // write theirs in the same folder at the same time).
    let leftovers: Vec<_> = std::fs::read_dir(out.parent().unwrap())
        .unwrap()
        .flatten()
        .filter(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            n.starts_with("default.png.") && n.ends_with(".tmp")
        })
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn reference_and_fast_write_the_same_png() {
    let (a, b) = (tmp("ref.png"), tmp("fast.png"));
    let common = [
        "render",
        "--phantom-size",
        "48,40,56",
        "--size",
        "64x64",
        "--azimuth",
        "40",
        "--elevation",
        "-20",
    ];
    let mut ra = common.to_vec();
    ra.extend(["--renderer", "reference", "-o", a.to_str().unwrap()]);
    let mut rb = common.to_vec();
    rb.extend(["--brick", "8x16x4", "--threads", "2", "--smt", "2", "-o", b.to_str().unwrap()]);
    assert!(brickcast(&ra).status.success());
    assert!(brickcast(&rb).status.success());
    assert_eq!(std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
}

/// `--isa` at every level writes the reference's PNG; `bench --compare-isa`
/// reports every level and that their images agree.
#[test]
fn every_isa_level_writes_the_same_png() {
    let want = tmp("isa-ref.png");
    let common = [
        "render",
        "--phantom-size",
        "44,52,40",
        "--size",
        "48x40",
        "--azimuth",
        "-35",
        "--elevation",
        "25",
    ];
    let mut r = common.to_vec();
    r.extend(["--renderer", "reference", "-o", want.to_str().unwrap()]);
    assert!(brickcast(&r).status.success());
    for isa in ["scalar", "portable", "avx2", "avx512"] {
        let out = tmp(&format!("isa-{isa}.png"));
        let mut r = common.to_vec();
        r.extend(["--isa", isa, "-o", out.to_str().unwrap()]);
        let o = brickcast(&r);
        if !o.status.success() {
            // A level this CPU lacks is a clear error, never a crash.
            assert_clean_error(&o, &["does not support", isa]);
            continue;
        }
        assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&want).unwrap(), "{isa}");
    }
    let o = brickcast(&[
        "render",
        "--phantom-size",
        "32,32,32",
        "--isa",
        "sse9",
        "-o",
        tmp("x.png").to_str().unwrap(),
    ]);
    assert_clean_error(&o, &["sse9", "avx512"]);
    let o = brickcast(&[
        "bench",
        "--phantom-size",
        "40,40,40",
        "--size",
        "32x32",
        "--frames",
        "2",
        "--compare-isa",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["images_identical"], true);
    let levels: Vec<&str> = j["isa_compare"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["isa"].as_str().unwrap())
        .collect();
    assert_eq!(levels[..2], ["scalar", "portable"]);
}

#[test]
fn phantom_then_info_json() {
    let f = tmp("ph.nrrd");
    let o = brickcast(&["phantom", "-o", f.to_str().unwrap(), "--size", "40,44,48"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = brickcast(&["info", f.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["dims"], serde_json::json!([40, 44, 48]));
    assert_eq!(j["direction"].as_array().unwrap().len(), 9);
    assert_eq!(j["dtype"], "int16");
    let sp: Vec<f64> = j["spacing"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!((sp[0] - 256.0 / 40.0).abs() < 1e-6 && (sp[2] - 256.0 / 48.0).abs() < 1e-6, "{sp:?}");
    let vr = j["value_range"].as_array().unwrap();
    // Air (−1000 ± noise) and bone (partial-volume blurred at this coarse size).
    assert!(vr[0].as_f64().unwrap() <= -1000.0 && vr[1].as_f64().unwrap() >= 500.0, "{vr:?}");
}

#[test]
fn debug_pixel_prints_every_sample() {
    let o = brickcast(&[
        "render",
        "--phantom-size",
        "32,32,32",
        "--size",
        "16x16",
        "--debug-pixel",
        "8,8",
        "-o",
        tmp("dbg.png").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("pixel 8,8:") && out.contains("case") && out.lines().count() > 10,
        "{out}"
    );
}

#[test]
fn bad_flags_are_clear_errors() {
    let out = tmp("x.png");
    let o = out.to_str().unwrap();
    assert_clean_error(&brickcast(&["render", "--brick", "24", "-o", o]), &["power of two"]);
    assert_clean_error(&brickcast(&["render", "--size", "0x5", "-o", o]), &["size"]);
    assert_clean_error(
        &brickcast(&["render", "--ert", "2", "-o", o, "--phantom-size", "8,8,8"]),
        &["termination"],
    );
    assert_clean_error(
        &brickcast(&["render", "--sample-distance", "0", "-o", o, "--phantom-size", "8,8,8"]),
        &["sample distance"],
    );
    assert_clean_error(
        &brickcast(&["render", "--zoom", "-3", "-o", o, "--phantom-size", "8,8,8"]),
        &["zoom"],
    );
    assert_clean_error(
        &brickcast(&["render", "--preset", "ct-bones", "-o", o, "--phantom-size", "8,8,8"]),
        &["unknown preset"],
    );
    assert_clean_error(
        &brickcast(&["render", "--threads", "0", "-o", o, "--phantom-size", "8,8,8"]),
        &["threads"],
    );
    assert_clean_error(
        &brickcast(&["render", "--phantom-size", "1000000,1000000,1000000", "-o", o]),
        &["too large"],
    );
    assert_clean_error(
        &brickcast(&[
            "render",
            "--debug-pixel",
            "99,99",
            "--size",
            "8x8",
            "-o",
            o,
            "--phantom-size",
            "8,8,8",
        ]),
        &["outside"],
    );
    assert_clean_error(&brickcast(&["render", "--background", "2,0,0", "-o", o]), &["[0, 1]"]);
}

#[test]
fn bad_files_are_clear_errors() {
    let o = tmp("y.png");
    let o = o.to_str().unwrap();
    let missing = tmp("does-not-exist.nrrd");
    assert_clean_error(
        &brickcast(&["render", missing.to_str().unwrap(), "-o", o]),
        &["does-not-exist.nrrd"],
    );
    // NRRD header lying about its size.
    let lying = tmp("lying.nrrd");
    std::fs::write(
        &lying,
        b"NRRD0004\ntype: short\ndimension: 3\nsizes: 64 64 64\nencoding: raw\nendian: little\n\n\x01\x02\x03\x04",
    )
    .unwrap();
    assert_clean_error(&brickcast(&["info", lying.to_str().unwrap()]), &["lying.nrrd", "truncated"]);
    // Absurd dims must fail before allocating.
    let huge = tmp("huge.nrrd");
    std::fs::write(
        &huge,
        b"NRRD0004\ntype: short\ndimension: 3\nsizes: 1000000 1000000 1000000\nencoding: raw\nendian: little\n\n\x00\x00",
    )
    .unwrap();
    assert_clean_error(&brickcast(&["info", huge.to_str().unwrap()]), &["huge.nrrd"]);
    // Unknown type.
    let unk = tmp("unk.nrrd");
    std::fs::write(&unk, b"NRRD0004\ntype: quaternion\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n").unwrap();
    assert_clean_error(&brickcast(&["info", unk.to_str().unwrap()]), &["unk.nrrd", "quaternion"]);
    // A bad transfer-function file.
    let tf = tmp("bad-tf.json");
    std::fs::write(&tf, br#"{"colors": [[0, 1, 1, 1]], "opacities": [[10, 0.5], [0, 0.2]]}"#).unwrap();
    assert_clean_error(
        &brickcast(&["render", "--tf", tf.to_str().unwrap(), "--phantom-size", "8,8,8", "-o", o]),
        &["bad-tf.json", "sorted"],
    );
    // Raw file shorter than its flags say.
    let raw = tmp("short.raw");
    std::fs::write(&raw, [0u8; 100]).unwrap();
    assert_clean_error(
        &brickcast(&["info", raw.to_str().unwrap(), "--raw-dims", "10,10,10", "--raw-type", "int16"]),
        &["short.raw"],
    );
}

#[test]
fn bench_json_has_the_promised_fields() {
    let o = brickcast(&["bench", "--phantom-size", "32,32,32", "--size", "32x32", "--frames", "3", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in ["median_ms", "min_ms", "max_ms", "fps", "samples_per_s", "peak_rss_mib", "settings"] {
        assert!(j.get(k).is_some(), "missing {k}: {j}");
    }
    assert!(j["samples_per_s"].as_f64().unwrap() > 0.0);
}

/// `brickcast view ARGS` until it prints its URL: the child, the URL, and
/// what it wrote to stderr by then (its warnings come right after the URL).
fn view_url(args: &[&str], env: &[(&str, &str)]) -> (std::process::Child, String) {
    use std::io::BufRead;
    let mut child = Command::new(env!("CARGO_BIN_EXE_brickcast"))
        .args(["view", "--no-browser", "--port", "0", "--phantom-size", "16,16,16"])
        .args(args)
        .env_remove("BRICKCAST_TOKEN")
        .envs(env.iter().copied())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run brickcast view");
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let url = line.split_whitespace().nth(2).expect("a URL").to_string();
    (child, url)
}

/// Status of `GET path` on the viewer at `url`.
fn status_of(url: &str, path: &str) -> u16 {
    use std::io::{Read, Write};
    let port = url.rsplit_once(':').unwrap().1.split('/').next().unwrap();
    let mut s = std::net::TcpStream::connect(("127.0.0.1", port.parse::<u16>().unwrap())).unwrap();
    write!(s, "GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nConnection: close\r\n\r\n").unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).unwrap();
    out.split(' ').nth(1).unwrap().parse().unwrap()
}

fn stop(mut child: std::process::Child) -> String {
    use std::io::Read;
    child.kill().unwrap();
    child.wait().unwrap();
    let mut e = String::new();
    child.stderr.take().unwrap().read_to_string(&mut e).unwrap();
    e
}

#[test]
fn view_off_loopback_requires_a_token_printed_once_in_the_url() {
    let (child, url) = view_url(&["--host", "0.0.0.0"], &[]);
    let token = url.split_once("/?token=").expect("a token in the URL").1.to_string();
    assert!(token.len() == 48 && token.bytes().all(|b| b.is_ascii_hexdigit()), "{url}");
    assert_eq!(status_of(&url, "/api/info"), 403);
    assert_eq!(status_of(&url, &format!("/?token={token}")), 303);
    let e = stop(child);
    assert!(!e.contains(&token), "the token was printed again: {e}");

    // From a file (not on the command line); --token warns; --no-token warns louder.
    let file = tmp("token");
    std::fs::write(&file, "from-a-file-0123456789\n").unwrap();
    let (child, url) = view_url(&["--host", "0.0.0.0", "--token-file", file.to_str().unwrap()], &[]);
    assert!(url.ends_with("/?token=from-a-file-0123456789"), "{url}");
    stop(child);
    let (child, url) = view_url(&["--host", "0.0.0.0"], &[("BRICKCAST_TOKEN", "from-the-env-0123")]);
    assert!(url.ends_with("/?token=from-the-env-0123"), "{url}");
    stop(child);
    let (child, _) = view_url(&["--host", "0.0.0.0", "--token", "on-the-command-line"], &[]);
    assert!(stop(child).contains("visible to other users"));
    let (child, url) = view_url(&["--host", "0.0.0.0", "--no-token"], &[]);
    assert!(!url.contains("token="), "{url}");
    assert_eq!(status_of(&url, "/api/info"), 200);
    assert!(stop(child).contains("WITHOUT A TOKEN"));
    // On loopback no token is needed.
    let (child, url) = view_url(&[], &[]);
    assert_eq!(status_of(&url, "/api/info"), 200);
    stop(child);
    assert_clean_error(&brickcast(&["view", "--token", "a b", "--no-browser", "--port", "0"]), &["token"]);
}

// ---- issue 14: never lose a user's file, never abort ----

/// A small phantom NRRD to use as an input.
fn small_input(name: &str) -> PathBuf {
    let p = tmp(name);
    let o = brickcast(&["phantom", "--size", "8,8,8", "-o", p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    p
}

#[test]
fn output_equal_to_the_input_is_refused_and_the_input_kept() {
    let input = small_input("keep-me.nrrd");
    let before = std::fs::read(&input).unwrap();
    let i = input.to_str().unwrap();
    for force in [false, true] {
        let mut args = vec!["render", i, "--size", "8x8", "-o", i];
        if force {
            args.push("--force");
        }
        assert_clean_error(&brickcast(&args), &["would overwrite the input"]);
    }
    // The same file through a symlink and a hard link.
    let (sym, hard) = (tmp("keep-me-sym.png"), tmp("keep-me-hard.png"));
    let _ = std::fs::remove_file(&sym);
    let _ = std::fs::remove_file(&hard);
    std::os::unix::fs::symlink(&input, &sym).unwrap();
    std::fs::hard_link(&input, &hard).unwrap();
    for o in [&sym, &hard] {
        assert_clean_error(
            &brickcast(&["render", i, "--size", "8x8", "-o", o.to_str().unwrap()]),
            &["would overwrite the input"],
        );
    }
    assert_eq!(std::fs::read(&input).unwrap(), before);
}

#[test]
fn output_over_a_detached_data_file_or_into_a_dicom_folder_is_refused() {
    let raw = tmp("detached.raw");
    std::fs::write(&raw, [0u8; 16]).unwrap();
    let nhdr = tmp("detached.nhdr");
    std::fs::write(
        &nhdr,
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 4\nencoding: raw\ndata file: detached.raw\n",
    )
    .unwrap();
    let o = brickcast(&["render", nhdr.to_str().unwrap(), "-o", raw.to_str().unwrap(), "--force"]);
    assert_clean_error(&o, &["would overwrite the input", "detached.raw"]);
    assert_eq!(std::fs::read(&raw).unwrap(), [0u8; 16]);
    let dir = tmp("dicom-folder");
    std::fs::create_dir_all(&dir).unwrap();
    let slice = dir.join("IM0001");
    std::fs::write(&slice, b"not really DICOM").unwrap();
    let o = brickcast(&["render", dir.to_str().unwrap(), "-o", slice.to_str().unwrap(), "--force"]);
    assert_clean_error(&o, &["would overwrite the input"]);
}

#[test]
fn output_whose_extension_is_not_png_needs_force() {
    let out = tmp("not-an-image.nrrd");
    let o = out.to_str().unwrap();
    assert_clean_error(
        &brickcast(&["render", "--phantom-size", "8,8,8", "--size", "8x8", "-o", o]),
        &["--force", ".png"],
    );
    assert!(!out.exists());
    let ok = brickcast(&["render", "--phantom-size", "8,8,8", "--size", "8x8", "-o", o, "--force"]);
    assert!(ok.status.success(), "{}", stderr(&ok));
    assert_eq!(&std::fs::read(&out).unwrap()[1..4], b"PNG");
}

#[test]
fn output_symlink_is_followed_and_devices_are_written_through() {
    let (real, link) = (tmp("real-target.png"), tmp("the-link.png"));
    std::fs::write(&real, b"old").unwrap();
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(&real, &link).unwrap();
    let o = brickcast(&["render", "--phantom-size", "8,8,8", "--size", "8x8", "-o", link.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
    assert_eq!(&std::fs::read(&real).unwrap()[1..4], b"PNG");
    let o = brickcast(&["render", "--phantom-size", "8,8,8", "--size", "8x8", "-o", "/dev/null"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!std::fs::metadata("/dev/null").unwrap().is_file());
    let o = brickcast(&["render", "--phantom-size", "8,8,8", "--size", "8x8", "-o", "/dev/full"]);
    assert_clean_error(&o, &["/dev/full", "no space"]);
}

#[test]
fn tf_from_dev_zero_is_refused_at_once() {
    let t = std::time::Instant::now();
    let o = brickcast(&[
        "render",
        "--phantom-size",
        "8,8,8",
        "--size",
        "8x8",
        "--tf",
        "/dev/zero",
        "-o",
        tmp("z.png").to_str().unwrap(),
    ]);
    assert_clean_error(&o, &["/dev/zero", "limit"]);
    assert!(t.elapsed().as_secs() < 20, "took {:?}", t.elapsed());
}

#[test]
fn info_into_a_closed_pipe_exits_quietly() {
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_brickcast"))
        .args(["info", "--phantom-size", "64,64,64"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The reader goes away before the phantom is built and anything printed.
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let e = stderr(&o);
    assert!(!e.contains("panicked") && !e.contains("Broken pipe"), "{e}");
}

#[test]
fn frame_beyond_a_single_volume_is_an_error() {
    let input = small_input("one-frame.nrrd");
    assert_clean_error(
        &brickcast(&["info", input.to_str().unwrap(), "--frame", "3"]),
        &["frame 3", "single volume"],
    );
    assert_clean_error(&brickcast(&["info", "--phantom-size", "8,8,8", "--frame", "1"]), &["--frame 1"]);
    assert!(brickcast(&["info", input.to_str().unwrap(), "--frame", "0"]).status.success());
}

#[test]
fn errors_print_numbers_short_and_the_os_error_once() {
    let o = brickcast(&[
        "render",
        "--phantom-size",
        "8,8,8",
        "--zoom",
        "1e300",
        "-o",
        tmp("n.png").to_str().unwrap(),
    ]);
    assert_clean_error(&o, &["1e300"]);
    assert!(!stderr(&o).contains("000000000"), "{}", stderr(&o));
    let o = brickcast(&["render", "/no/such/input.nrrd", "-o", tmp("m.png").to_str().unwrap()]);
    assert_clean_error(&o, &["input.nrrd"]);
    assert_eq!(stderr(&o).matches("os error 2").count(), 1, "{}", stderr(&o));
}

#[test]
fn brick_4096_is_clamped_to_the_volume_not_aborted() {
    let out = tmp("big-brick.png");
    let o = brickcast(&[
        "render",
        "--phantom-size",
        "24,20,9",
        "--size",
        "16x16",
        "--brick",
        "4096",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let same = tmp("small-brick.png");
    let o = brickcast(&[
        "render",
        "--phantom-size",
        "24,20,9",
        "--size",
        "16x16",
        "--brick",
        "32",
        "-o",
        same.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read(out).unwrap(), std::fs::read(same).unwrap());
}

/// Runs brickcast with its address space limited to `mib` MiB (`ulimit -v`).
fn brickcast_limited(mib: u64, args: &[&str]) -> Output {
    let cmd = format!("ulimit -v {} && exec \"$0\" \"$@\"", mib << 10);
    Command::new("sh")
        .arg("-c")
        .arg(cmd)
        .arg(env!("CARGO_BIN_EXE_brickcast"))
        .args(args)
        .output()
        .expect("run brickcast under ulimit")
}

#[test]
fn image_too_large_for_memory_is_a_one_line_error_not_an_abort() {
    let out = tmp("huge-image.png");
    for renderer in ["fast", "reference"] {
        let o = brickcast_limited(
            1024,
            &[
                "render",
                "--phantom-size",
                "8,8,8",
                "--size",
                "16384x16384",
                "--renderer",
                renderer,
                "-o",
                out.to_str().unwrap(),
            ],
        );
        assert_clean_error(&o, &["out of memory", "16384x16384"]);
        assert_eq!(stderr(&o).lines().count(), 1, "{}", stderr(&o));
        assert!(!out.exists());
    }
}

/// Issue 14, item 5: the bricked copy of the volume (and its §5 structures)
/// is allocated fallibly. A 257³ volume (34 MB) in 256³ bricks pads to 512³
/// (256 MiB of bricks): under a 320 MiB address space (the process itself
/// reserves ~100 MiB: thread stacks and malloc arenas) the bricks cannot be
/// had, which is a one-line error naming them, not an abort.
#[test]
fn bricks_too_large_for_memory_are_a_one_line_error_not_an_abort() {
    let out = tmp("huge-bricks.png");
    let args = [
        "render",
        "--phantom-size",
        "257,257,257",
        "--size",
        "16x16",
        "-o",
        out.to_str().unwrap(),
    ];
    let o = brickcast_limited(320, &[&args[..], &["--brick", "256"]].concat());
    assert_clean_error(&o, &["out of memory", "257x257x257 volume's 256x256x256 bricks needs 257 MiB"]);
    assert_eq!(stderr(&o).lines().count(), 1, "{}", stderr(&o));
    assert!(!out.exists());
    // The same volume in the default 32³ bricks (288³, 46 MiB) fits.
    let o = brickcast_limited(320, &args);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn series_with_an_unreadable_slice_warns_and_strict_refuses_it() {
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/lidc-idri-0001");
    if !src.is_dir() {
        eprintln!("note: data/ is absent, test skipped (run scripts/fetch-sample-data.sh)");
        return;
    }
    let dir = tmp("lost-slice");
    std::fs::create_dir_all(&dir).unwrap();
    let mut names: Vec<_> = std::fs::read_dir(&src)
        .unwrap()
        .flatten()
        .map(|e| e.file_name())
        .filter(|n| n.to_string_lossy().ends_with(".dcm"))
        .collect();
    names.sort();
    for n in &names {
        std::fs::copy(src.join(n), dir.join(n)).unwrap();
    }
    let mut junk = std::fs::read(dir.join(names.last().unwrap())).unwrap();
    junk.extend([0x5a; 1001]);
    std::fs::write(dir.join(names.last().unwrap()), junk).unwrap();
    let d = dir.to_str().unwrap();
    let o = brickcast(&["info", d]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("warning:") && stderr(&o).contains("missing slices"),
        "{}",
        stderr(&o)
    );
    assert_clean_error(&brickcast(&["info", d, "--strict"]), &["missing slices", "--strict"]);
}

#[test]
fn origin_or_spacing_of_1e300_is_an_error_not_an_endless_ray() {
    // Found by tests/reliability: both rendered with an overflow panic.
    for (name, field) in [
        ("far-origin.nrrd", "space origin: (0,1e300,0)\nspace: LPS\n"),
        ("wide-voxel.nrrd", "spacings: 1 1e300 2\n"),
    ] {
        let p = tmp(name);
        let mut bytes = format!("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\n{field}encoding: raw\n\n").into_bytes();
        bytes.extend([0u8, 1, 2, 3, 4, 5, 6, 7]);
        std::fs::write(&p, bytes).unwrap();
        let o = brickcast(&[
            "render",
            p.to_str().unwrap(),
            "--size",
            "8x8",
            "-o",
            tmp("far.png").to_str().unwrap(),
        ]);
        assert_clean_error(&o, &[name, "1e300"]);
    }
}

#[test]
fn brick_too_large_for_a_block_gradient_cache_renders_the_same_image() {
    // 128x128x256 bricks: a block cache per worker would be 50 MiB each.
    let (big, small) = (tmp("cache-big-brick.png"), tmp("cache-small-brick.png"));
    for (brick, out) in [("128x128x256", &big), ("32", &small)] {
        let o = brickcast(&[
            "render",
            "--phantom-size",
            "128,128,160",
            "--size",
            "24x24",
            "--gradient-cache",
            "block",
            "--brick",
            brick,
            "-o",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    assert_eq!(std::fs::read(big).unwrap(), std::fs::read(small).unwrap());
}
