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

/// `--debug-pixel` with `extra` flags: its stdout, and the sample count
/// and final RGBA of its first line.
fn debug_pixel(extra: &[&str]) -> (String, usize, String) {
    let out = tmp(&format!("dbg{}.png", extra.join("").replace('-', "")));
    let mut args = vec![
        "render",
        "--phantom-size",
        "32,32,32",
        "--size",
        "16x16",
        "--debug-pixel",
        "8,8",
        "-o",
    ];
    args.push(out.to_str().unwrap());
    args.extend_from_slice(extra);
    let o = brickcast(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    // "pixel 8,8: N samples, final premultiplied RGBA [...]".
    let first = out.lines().next().unwrap_or_default().to_string();
    let n: usize = first
        .strip_prefix("pixel 8,8: ")
        .and_then(|r| r.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no sample count: {out}"));
    let rgba = first
        .split("RGBA ")
        .nth(1)
        .and_then(|r| r.split(']').next())
        .unwrap_or_else(|| panic!("no RGBA: {out}"));
    (out, n, rgba.to_string())
}

#[test]
fn debug_pixel_prints_every_sample() {
    for extra in [
        &[][..],
        &["--traversal", "ray"],
        &["--layout", "linear"],
        &["--renderer", "reference"],
    ] {
        let (out, n, _) = debug_pixel(extra);
        let rows = out.lines().filter(|l| l.split_whitespace().next() == Some("sample")).count();
        assert!(n > 0 && out.contains("case") && rows == n, "{extra:?}: {out}");
    }
    // The fast renderer's trace: where the ray started and the blocks it was marched in.
    let (out, _, _) = debug_pixel(&[]);
    assert!(
        out.lines().nth(1).is_some_and(|l| l.starts_with("ray: ") && l.contains("blocks")),
        "{out}"
    );
}

#[test]
fn debug_pixel_of_the_fast_renderer_ends_where_the_reference_does() {
    // The fast renderer skips invisible samples, so it lists fewer, but its
    // pixel is the reference's bit for bit ({:?} of f32 round-trips).
    let (_, fast_n, fast) = debug_pixel(&[]);
    let (_, ref_n, reference) = debug_pixel(&["--renderer", "reference"]);
    assert_eq!(fast, reference);
    assert!(fast_n <= ref_n, "{fast_n} > {ref_n}");
}

/// The PNG bytes of the 24³ phantom rendered at 48×48 with `extra` flags.
fn phantom_png(name: &str, extra: &[&str]) -> Vec<u8> {
    let out = tmp(name);
    let mut args = vec!["render", "--phantom-size", "24,24,24", "--size", "48x48", "-o"];
    args.push(out.to_str().unwrap());
    args.extend_from_slice(extra);
    let o = brickcast(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::read(out).unwrap()
}

#[test]
fn interpolation_nearest_renders_true_voxels_and_the_reference_agrees() {
    let png = phantom_png;
    let nearest = png("nearest.png", &["--interpolation", "nearest"]);
    assert_eq!(
        nearest,
        png("nearest-ref.png", &["--interpolation", "nearest", "--renderer", "reference"])
    );
    assert_ne!(nearest, png("linear.png", &["--interpolation", "linear"]));
    assert_eq!(png("trilinear.png", &["--interpolation", "trilinear"]), png("default.png", &[]));
}

#[test]
fn quality_high_preintegrates_and_the_reference_agrees() {
    let png = phantom_png;
    let high = png("high.png", &["--quality", "high"]);
    assert_eq!(high, png("high-ref.png", &["--quality", "high", "--renderer", "reference"]));
    assert_ne!(high, png("exact.png", &["--quality", "exact"]));
    assert_eq!(png("exact2.png", &["--quality", "exact"]), png("default-q.png", &[]));
    let o = tmp("q.png");
    assert_clean_error(
        &brickcast(&["render", "--quality", "best", "-o", o.to_str().unwrap(), "--phantom-size", "8,8,8"]),
        &["quality", "exact, high"],
    );
    // bench reports the quality it measured.
    let b = brickcast(&[
        "bench",
        "--phantom-size",
        "16,16,16",
        "--size",
        "16x16",
        "--frames",
        "1",
        "--quality",
        "high",
        "--json",
    ]);
    assert!(b.status.success(), "{}", stderr(&b));
    let j: serde_json::Value = serde_json::from_slice(&b.stdout).unwrap();
    assert_eq!(j["settings"]["quality"], "high");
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
        &brickcast(&["render", "--preset", "ct-bonez", "-o", o, "--phantom-size", "8,8,8"]),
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
    assert_clean_error(
        &brickcast(&["render", "--interpolation", "cubic", "-o", o, "--phantom-size", "8,8,8"]),
        &["interpolation", "linear, nearest"],
    );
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

/// `--error`: the exact renderer's error against Δs/8 is small and shrinks
/// as the sample distance does (point sampling converges).
#[test]
fn bench_error_shrinks_with_the_sample_distance() {
    let error_at = |sd: &str| {
        let args = "bench --phantom-size 48,48,48 --size 48x48 --frames 1 --preset bone --error --json --sample-distance";
        let o = brickcast(&[args.split(' ').collect(), vec![sd]].concat());
        assert!(o.status.success(), "{}", stderr(&o));
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let e = &j["error_vs_converged"];
        (e["rmse"].as_f64().unwrap(), e["ssim"].as_f64().unwrap())
    };
    let (fine, coarse) = (error_at("1"), error_at("8"));
    assert!(fine.0 < coarse.0 && fine.1 > coarse.1, "fine {fine:?}, coarse {coarse:?}");
    assert!(fine.0 > 0.0 && fine.1 <= 1.0 && coarse.1 > 0.0, "fine {fine:?}, coarse {coarse:?}");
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
/// One malloc arena: glibc reserves 64 MiB of address space per arena and
/// makes one per thread that meets contention, so without it the space
/// left depends on how the threads happened to interleave (CI saw the 46
/// MiB case below fail under 320 MiB on a loaded machine).
fn brickcast_limited(mib: u64, args: &[&str]) -> Output {
    let cmd = format!("ulimit -v {} && exec \"$0\" \"$@\"", mib << 10);
    Command::new("sh")
        .env("MALLOC_ARENA_MAX", "1")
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
/// (256 MiB of bricks): under a 240 MiB address space the bricks cannot be
/// had, which is a one-line error naming them, not an abort. (With one
/// malloc arena the 256³ bricks first fit at 320 MiB, the 32³ ones fit at
/// 180 MiB: 80 and 60 MiB of margin.)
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
    let o = brickcast_limited(240, &[&args[..], &["--brick", "256"]].concat());
    assert_clean_error(&o, &["out of memory", "257x257x257 volume's 256x256x256 bricks needs 257 MiB"]);
    assert_eq!(stderr(&o).lines().count(), 1, "{}", stderr(&o));
    assert!(!out.exists());
    // The same volume in the default 32³ bricks (288³, 46 MiB) fits.
    let o = brickcast_limited(240, &args);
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

#[test]
fn slicer_presets_are_listed_exported_and_read_back() {
    let list = brickcast(&["presets"]);
    assert!(list.status.success(), "{}", stderr(&list));
    let text = String::from_utf8_lossy(&list.stdout);
    assert_eq!(text.lines().count(), 8 + 25, "{text}");
    assert!(text.contains("CT-Coronary-Arteries-3") && text.lines().any(|l| l.starts_with("bone ")));
    let json = brickcast(&["presets", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    assert_eq!(v.as_array().unwrap().len(), 33);
    // Export Slicer's CT-Bone as .vp.json; rendering it through --tf gives
    // the very image of --preset (any case), shading and lighting included.
    let vp = tmp("bone.vp.json");
    let e = brickcast(&["presets", "--export", "ct-bone", "-o", vp.to_str().unwrap()]);
    assert!(e.status.success(), "{}", stderr(&e));
    let render = |extra: &[&str], name: &str| {
        let out = tmp(name);
        let mut args = vec![
            "render",
            "-o",
            out.to_str().unwrap(),
            "--phantom-size",
            "48,48,48",
            "--size",
            "64x64",
        ];
        args.extend_from_slice(extra);
        let o = brickcast(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read(out).unwrap()
    };
    let by_name = render(&["--preset", "CT-BONE"], "by-name.png");
    assert_eq!(render(&["--tf", vp.to_str().unwrap()], "by-file.png"), by_name);
    assert_ne!(render(&["--preset", "CT-Bone", "--shading", "off"], "flat.png"), by_name);
    assert_ne!(render(&["--preset", "CT-Bone", "--specular", "1"], "shiny.png"), by_name);
    // An MRML file of several presets needs --preset to pick one.
    let xml = tmp("presets.xml");
    std::fs::write(&xml, include_str!("../../core/presets/slicer-presets.xml")).unwrap();
    assert_clean_error(
        &brickcast(&["render", "--tf", xml.to_str().unwrap(), "-o", "x.png"]),
        &["pick one by name", "--preset NAME"],
    );
    assert_eq!(
        render(&["--tf", xml.to_str().unwrap(), "--preset", "CT-Bone"], "from-xml.png"),
        by_name
    );
    let bad = tmp("bad.vp");
    std::fs::write(&bad, "1\n1\n0.9\n0.1\n0.2\n10\n6 0 0 100 1\n4 0 1 255 1\n8 0 0 0 0 100 1 1 1\n").unwrap();
    assert_clean_error(
        &brickcast(&["render", "--tf", bad.to_str().unwrap(), "-o", "x.png"]),
        &["bad.vp", "count says 6"],
    );
}

// ---- issue 17: VTK ImageData ----

#[test]
fn convert_to_vti_keeps_info_and_renders_the_same_png() {
    let nrrd = small_input("conv.nrrd");
    let (n, vti, back) = (nrrd.to_str().unwrap(), tmp("conv.vti"), tmp("conv-back.nrrd"));
    let v = vti.to_str().unwrap();
    let o = brickcast(&["convert", n, "-o", v]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = brickcast(&["convert", v, "-o", back.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let info = |p: &str| -> serde_json::Value {
        let o = brickcast(&["info", p, "--json"]);
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let (a, b, c) = (info(n), info(v), info(back.to_str().unwrap()));
    assert_eq!(b["format"], "vti");
    for key in ["dims", "spacing", "origin", "direction", "dtype", "value_range", "value_mapping"] {
        assert_eq!(a[key], b[key], "{key}");
        assert_eq!(a[key], c[key], "{key}");
    }
    let png = |input: &str, out: &str| {
        let p = tmp(out);
        let o = brickcast(&["render", input, "--size", "24x24", "-o", p.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read(p).unwrap()
    };
    assert_eq!(png(n, "conv-nrrd.png"), png(v, "conv-vti.png"));
    // The output's name must say its format; the input is never overwritten.
    assert_clean_error(
        &brickcast(&["convert", n, "-o", tmp("conv.mhd").to_str().unwrap()]),
        &[".vti, .nrrd or .ome.zarr"],
    );
    assert_clean_error(&brickcast(&["convert", v, "-o", v]), &["would overwrite the input"]);
    assert_clean_error(
        &brickcast(&["convert", n, "--format", "vti", "-o", tmp("conv.dat").to_str().unwrap()]),
        &["--force"],
    );
}

// ---- issue 15: OME-Zarr ----

#[test]
fn convert_to_ome_zarr_keeps_info_and_renders_the_same_png() {
    let nrrd = small_input("zconv.nrrd");
    let (n, store) = (nrrd.to_str().unwrap(), tmp("zconv.ome.zarr"));
    let _ = std::fs::remove_dir_all(&store);
    let z = store.to_str().unwrap();
    // Chunks of 4: a pyramid of 8³ and 4³.
    let o = brickcast(&["convert", n, "--chunk", "4", "-o", z]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(store.join("zarr.json").is_file() && store.join("0/zarr.json").is_file());
    let info = |p: &str| -> serde_json::Value {
        let o = brickcast(&["info", p, "--json"]);
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let (a, b) = (info(n), info(z));
    assert_eq!(b["format"], "ome-zarr");
    for key in ["dims", "spacing", "origin", "direction", "dtype", "value_range", "value_mapping"] {
        assert_eq!(a[key], b[key], "{key}");
    }
    let png = |input: &str, out: &str| {
        let p = tmp(out);
        let o = brickcast(&["render", input, "--size", "24x24", "-o", p.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read(p).unwrap()
    };
    assert_eq!(png(n, "zconv-nrrd.png"), png(z, "zconv-zarr.png"));
    // Level 1 of the pyramid: half the voxels a side (rounded up), twice the spacing.
    let o = brickcast(&["info", z, "--level", "1", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let c: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for axis in 0..3 {
        let d0 = a["dims"][axis].as_u64().unwrap();
        assert_eq!(c["dims"][axis].as_u64().unwrap(), d0.div_ceil(2), "{c}");
        let s0 = a["spacing"][axis].as_f64().unwrap();
        assert!((c["spacing"][axis].as_f64().unwrap() - 2.0 * s0).abs() < 1e-9, "{c}");
    }
    let out = tmp("zconv-budget.png");
    // 8³ needs 2.5 KiB to render, 4³ 320 B.
    let o = brickcast(&["info", z, "--memory-budget", "1KiB", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let c: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(c["dims"], serde_json::json!([4, 4, 4]), "{c}");
    let o = brickcast(&[
        "render",
        z,
        "--memory-budget",
        "1KiB",
        "--size",
        "24x24",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_clean_error(
        &brickcast(&["render", z, "--memory-budget", "16B", "-o", out.to_str().unwrap(), "--force"]),
        &["zconv.ome.zarr", "coarsest level", "memory budget of"],
    );
    assert_clean_error(&brickcast(&["info", z, "--level", "9"]), &["level 9 requested", "levels 0 to"]);
    assert_clean_error(
        &brickcast(&["info", n, "--level", "1"]),
        &["zconv.nrrd", "only OME-Zarr stores hold levels"],
    );
    assert_clean_error(&brickcast(&["info", n, "--memory-budget", "1GiB"]), &["zconv.nrrd", "one level"]);
    assert_clean_error(&brickcast(&["info", z, "--memory-budget", "2 parsecs"]), &["unknown unit"]);
    // An existing store is never overwritten, nor the input.
    assert_clean_error(&brickcast(&["convert", n, "-o", z]), &["exists already"]);
    assert_clean_error(&brickcast(&["convert", z, "-o", z]), &["would overwrite the input"]);
}

#[test]
fn bad_vti_files_are_clear_errors() {
    let p = tmp("bad.vti");
    std::fs::write(&p, "<VTKFile type=\"PolyData\"><PolyData></PolyData></VTKFile>").unwrap();
    assert_clean_error(&brickcast(&["info", p.to_str().unwrap()]), &["bad.vti", "PolyData"]);
    std::fs::write(&p, "<VTKFile type=\"ImageData\" header_type=\"UInt64\"><ImageData WholeExtent=\"0 9 0 9 0 9\"><Piece Extent=\"0 9 0 9 0 9\"><PointData><DataArray type=\"Int16\" Name=\"a\" format=\"appended\" offset=\"0\"/></PointData></Piece></ImageData><AppendedData encoding=\"raw\"> _\x08\0\0\0\0\0\0\0abcdefgh</AppendedData></VTKFile>").unwrap();
    assert_clean_error(
        &brickcast(&["render", p.to_str().unwrap(), "-o", tmp("bad.png").to_str().unwrap()]),
        &["bad.vti", "extents need 2000"],
    );
}

// ---- issue 17: coordinates users paste (RAS, LPS, VTK cameras) ----

/// An oblique int16 NRRD (rotated 20° about z, anisotropic, asymmetric
/// content) whose world bounds are not symmetric about any axis.
fn oblique_input(name: &str) -> PathBuf {
    let p = tmp(name);
    let (c, s) = (20f64.to_radians().cos(), 20f64.to_radians().sin());
    let header = format!(
        "NRRD0004\ntype: int16\ndimension: 3\nsizes: 24 20 16\nspace: left-posterior-superior\n\
         space directions: ({},{},0) ({},{},0) (0,0,1.5)\nspace origin: (-10,5,20)\nendian: little\nencoding: raw\n\n",
        0.9 * c,
        0.9 * s,
        -0.8 * s,
        0.8 * c
    );
    let mut bytes = header.into_bytes();
    for k in 0..16i32 {
        for j in 0..20i32 {
            for i in 0..24i32 {
                let v: i16 = if (i - 12).pow(2) + (j - 9).pow(2) + (k - 8).pow(2) < 40 || (i > 16 && j < 6) {
                    1200
                } else {
                    -1000
                };
                bytes.extend(v.to_le_bytes());
            }
        }
    }
    std::fs::write(&p, bytes).unwrap();
    p
}

fn render_png(input: &std::path::Path, name: &str, extra: &[&str]) -> Vec<u8> {
    let out = tmp(name);
    let mut args = vec!["render", input.to_str().unwrap(), "--size", "48x40", "-o", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = brickcast(&args);
    assert!(o.status.success(), "{extra:?}: {}", stderr(&o));
    std::fs::read(&out).unwrap()
}

fn info_json(input: &std::path::Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["info", input.to_str().unwrap(), "--json"];
    args.extend_from_slice(extra);
    let o = brickcast(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn a_ras_crop_or_clip_typed_as_slicer_shows_it_is_the_lps_one() {
    let input = oblique_input("oblique-crop.nrrd");
    let views = ["--azimuth", "30", "--elevation", "15", "--mode", "mip"];
    let whole = render_png(&input, "crop-none.png", &views);
    // LPS box x -5..8, y 0..14, z 22..35 is RAS x -8..5, y -14..0 (Slicer's numbers).
    let lps = render_png(&input, "crop-lps.png", &[&views[..], &["--crop", "-5,0,22,8,14,35"]].concat());
    let ras = render_png(
        &input,
        "crop-ras.png",
        &[&views[..], &["--space", "ras", "--crop", "-8,-14,22,5,0,35"]].concat(),
    );
    assert_ne!(whole, lps, "the crop must cut something away");
    assert_eq!(lps, ras, "same region, same image, bit for bit");
    // A clip plane: point and normal both flip.
    let lps = render_png(&input, "clip-lps.png", &[&views[..], &["--clip", "2,6,28,0.3,-1,0.2"]].concat());
    let ras = render_png(
        &input,
        "clip-ras.png",
        &[&views[..], &["--space", "ras", "--clip", "-2,-6,28,-0.3,1,0.2"]].concat(),
    );
    assert_ne!(whole, lps);
    assert_eq!(lps, ras);
}

#[test]
fn info_prints_origin_direction_and_bounds_in_the_space_asked_for() {
    let input = oblique_input("oblique-info.nrrd");
    let lps = info_json(&input, &[]);
    let ras = info_json(&input, &["--space", "ras"]);
    assert_eq!((lps["space"].as_str(), ras["space"].as_str()), (Some("lps"), Some("ras")));
    let f = |j: &serde_json::Value, k: &str| -> Vec<f64> { j[k].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect() };
    let (o, r) = (f(&lps, "origin"), f(&ras, "origin"));
    assert_eq!(o, [-10.0, 5.0, 20.0]);
    assert_eq!(r, [10.0, -5.0, 20.0]);
    let (dl, dr) = (f(&lps, "direction"), f(&ras, "direction"));
    for i in 0..9 {
        let sign = if i < 6 { -1.0 } else { 1.0 }; // rows x and y flip
        assert_eq!(dr[i], sign * dl[i] + 0.0, "direction[{i}]");
    }
    let b = |j: &serde_json::Value| -> Vec<Vec<f64>> {
        j["bounds"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect())
            .collect()
    };
    let (bl, br) = (b(&lps), b(&ras));
    for a in 0..2 {
        assert!(bl[0][a] < bl[1][a] && br[0][a] < br[1][a]);
        assert_eq!((br[0][a], br[1][a]), (-bl[1][a], -bl[0][a]), "axis {a} flips and re-sorts");
    }
    assert_eq!((br[0][2], br[1][2]), (bl[0][2], bl[1][2]));
    let text = String::from_utf8(brickcast(&["info", input.to_str().unwrap(), "--space", "ras"]).stdout).unwrap();
    assert!(text.contains("(RAS)") && text.contains("bounds"), "{text}");
}

#[test]
fn mode_and_projection_aliases_render_the_same_png() {
    let input = small_input("alias.nrrd");
    let a = render_png(&input, "alias-mip.png", &["--mode", "mip"]);
    assert_eq!(a, render_png(&input, "alias-max.png", &["--mode", "maximum"]));
    let a = render_png(&input, "alias-minip.png", &["--mode", "minip"]);
    assert_eq!(a, render_png(&input, "alias-min.png", &["--mode", "minimum"]));
    let a = render_png(&input, "alias-ortho.png", &["--projection", "ortho"]);
    assert_eq!(a, render_png(&input, "alias-orthographic.png", &["--projection", "orthographic"]));
    let o = brickcast(&["render", "--mode", "xray", "-o", tmp("x.png").to_str().unwrap()]);
    assert_clean_error(&o, &["xray", "maximum"]);
}

#[test]
fn a_camera_by_position_focal_point_and_view_up_is_the_vtk_camera() {
    let input = oblique_input("oblique-camera.nrrd");
    let bounds = info_json(&input, &[])["bounds"].clone();
    let c: Vec<f64> = (0..3)
        .map(|a| (bounds[0][a].as_f64().unwrap() + bounds[1][a].as_f64().unwrap()) / 2.0)
        .collect();
    // From the patient's front (−y in LPS) at the volume's centre, head up:
    // the default view, exactly (the direction is (0, 1, 0) to the bit).
    let default = render_png(&input, "cam-default.png", &[]);
    let (pos, focal) = (format!("{},{},{}", c[0], c[1] - 400.0, c[2]), format!("{},{},{}", c[0], c[1], c[2]));
    let lps = render_png(
        &input,
        "cam-lps.png",
        &["--camera-position", &pos, "--focal-point", &focal, "--view-up", "0,0,1"],
    );
    assert_eq!(default, lps);
    // The same camera typed in RAS (front is +y there), as Slicer shows it.
    let (pos, focal) = (
        format!("{},{},{}", -c[0], -c[1] + 400.0, c[2]),
        format!("{},{},{}", -c[0], -c[1], c[2]),
    );
    let ras = render_png(
        &input,
        "cam-ras.png",
        &["--space", "ras", "--camera-position", &pos, "--focal-point", &focal],
    );
    assert_eq!(default, ras);
    // Perspective: the eye is where it is told to be; another eye, another image.
    let eye_at = |back: f64, name: &str| {
        let eye = format!("{},{},{}", c[0], c[1] - back, c[2]);
        let args = [
            "--projection",
            "perspective",
            "--camera-position",
            &eye,
            "--focal-point",
            &focal_lps(&c),
        ];
        render_png(&input, name, &args)
    };
    let (a, b) = (eye_at(60.0, "cam-p1.png"), eye_at(90.0, "cam-p2.png"));
    assert_ne!(a, b);
    // Bad cameras: clear errors.
    let o = tmp("cam-bad.png");
    let bad = |extra: &[&str]| {
        let mut args = vec!["render", input.to_str().unwrap(), "-o", o.to_str().unwrap()];
        args.extend_from_slice(extra);
        brickcast(&args)
    };
    assert_clean_error(&bad(&["--camera-position", "1,2,3", "--focal-point", "1,2,3"]), &["focal point"]);
    assert_clean_error(
        &bad(&["--camera-position", "0,0,0", "--focal-point", "0,0,9", "--view-up", "0,0,1"]),
        &["parallel"],
    );
    assert_clean_error(&bad(&["--camera-position", "0,0,0"]), &["--focal-point"]);
    assert_clean_error(
        &bad(&["--camera-position", "0,-9,0", "--focal-point", "0,0,0", "--azimuth", "30"]),
        &["azimuth"],
    );
}

fn focal_lps(c: &[f64]) -> String {
    format!("{},{},{}", c[0], c[1], c[2])
}

#[test]
fn nifti_transform_rule_is_a_flag_and_info_names_the_transform() {
    // sform_code 2 (aligned) and a qform that disagree: ITK's rule takes the qform.
    let mut h = vec![0u8; 352];
    h[0..4].copy_from_slice(&348i32.to_le_bytes());
    for (i, d) in [3u16, 4, 3, 2, 1, 1, 1, 1].iter().enumerate() {
        h[40 + 2 * i..42 + 2 * i].copy_from_slice(&d.to_le_bytes());
    }
    h[70..72].copy_from_slice(&4i16.to_le_bytes());
    h[72..74].copy_from_slice(&16i16.to_le_bytes());
    for (i, p) in [1.0f32, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0].iter().enumerate() {
        h[76 + 4 * i..80 + 4 * i].copy_from_slice(&p.to_le_bytes());
    }
    h[108..112].copy_from_slice(&352f32.to_le_bytes());
    h[252..254].copy_from_slice(&1i16.to_le_bytes());
    h[254..256].copy_from_slice(&2i16.to_le_bytes());
    for (r, row) in [[1.0f32, 0.0, 0.0, 50.0], [0.0, 1.0, 0.0, 60.0], [0.0, 0.0, 1.0, 70.0]]
        .iter()
        .enumerate()
    {
        for (c, v) in row.iter().enumerate() {
            h[280 + 16 * r + 4 * c..284 + 16 * r + 4 * c].copy_from_slice(&v.to_le_bytes());
        }
    }
    h[344..348].copy_from_slice(b"n+1\0");
    h.extend(std::iter::repeat_n(0u8, 4 * 3 * 2 * 2));
    let p = tmp("aligned.nii");
    std::fs::write(&p, h).unwrap();
    let itk = info_json(&p, &[]);
    let nib = info_json(&p, &["--nifti-transform", "nibabel"]);
    assert_eq!(itk["origin"], serde_json::json!([0.0, 0.0, 0.0]));
    assert_eq!(nib["origin"], serde_json::json!([-50.0, -60.0, 70.0]));
    let notes = |j: &serde_json::Value| j["notes"].to_string();
    assert!(
        notes(&itk).contains("geometry from the qform") && notes(&itk).contains("ITK"),
        "{}",
        notes(&itk)
    );
    assert!(notes(&nib).contains("geometry from the sform"), "{}", notes(&nib));
    assert_clean_error(
        &brickcast(&["info", p.to_str().unwrap(), "--nifti-transform", "fsl"]),
        &["itk, nibabel"],
    );
}

fn sample(name: &str) -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data").join(name);
    p.exists().then_some(p).or_else(|| {
        println!("note: {name} absent; run scripts/fetch-sample-data.sh to test it");
        None
    })
}

/// `orbit --labels`: a turntable of a segmentation, whose first frame is
/// `render --labels`'s still.
#[test]
fn labels_orbit_starts_at_the_still() {
    let (Some(ct), Some(seg)) = (sample("CTChest4.nrrd"), sample("slicer-seg/Segmentation.seg.nrrd")) else {
        return;
    };
    let (ct, seg) = (ct.to_str().unwrap(), seg.to_str().unwrap());
    let (still, frames) = (tmp("labels-still.png"), tmp("labels-orbit"));
    let _ = std::fs::remove_dir_all(&frames);
    let common = ["--labels", seg, "--size", "40x40"];
    let o = brickcast(&[&["render", ct][..], &common, &["-o", still.to_str().unwrap()]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let o = brickcast(
        &[
            &["orbit", ct][..],
            &common,
            &["--frames", "2", "--frames-dir", frames.to_str().unwrap()],
        ]
        .concat(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(&still).unwrap(),
        std::fs::read(frames.join("frame-00000.png")).unwrap()
    );
    assert_ne!(
        std::fs::read(&still).unwrap(),
        std::fs::read(frames.join("frame-00001.png")).unwrap()
    );
}

/// `render --labels` with a Slicer segmentation in every mode, `info
/// --labels` listing its segments, and bad label input.
#[test]
fn labels_render_and_list() {
    let (Some(ct), Some(seg)) = (sample("CTChest4.nrrd"), sample("slicer-seg/Segmentation.seg.nrrd")) else {
        return;
    };
    let (ct, seg) = (ct.to_str().unwrap(), seg.to_str().unwrap());
    let colors = tmp("labels.json");
    std::fs::write(&colors, r#"{"tissue": {"visible": false}, "5": {"color": [255, 0, 0]}}"#).unwrap();
    for mode in ["alone", "fused", "colorize"] {
        let out = tmp(&format!("labels-{mode}.png"));
        let o = brickcast(&[
            "render",
            ct,
            "--labels",
            seg,
            "--label-mode",
            mode,
            "--label-colors",
            colors.to_str().unwrap(),
            "--size",
            "64x64",
            "-o",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{mode}: {}", stderr(&o));
        assert!(std::fs::metadata(&out).unwrap().len() > 100);
    }
    let o = brickcast(&["info", ct, "--labels", seg, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let labels = j["labels"].as_array().unwrap();
    assert_eq!(labels.len(), 7);
    assert_eq!(labels[4]["name"], "right lung");
    assert_eq!(labels[4]["voxels"], 34450);
    let ml = labels[4]["ml"].as_f64().unwrap();
    assert!((ml - 34450.0 * 3.04687595367432f64.powi(2) * 10.0 / 1000.0).abs() < 1e-6, "{ml}");

    // A class list (TotalSegmentator's CSV) renames; JSON edits after it apply on top.
    let classes = tmp("classes.csv");
    std::fs::write(&classes, "value,name\n5,lung_right\n99,absent\n").unwrap();
    let recolor = tmp("recolor.json");
    std::fs::write(&recolor, r#"{"lung_right": {"color": [0, 0, 255]}}"#).unwrap();
    let (c, r) = (classes.to_str().unwrap(), recolor.to_str().unwrap());
    let o = brickcast(&["info", ct, "--labels", seg, "--label-colors", c, "--label-colors", r, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("named 1 label(s); 1 listed value(s) are not in the map"),
        "{}",
        stderr(&o)
    );
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["labels"][4]["name"], "lung_right");
    assert_eq!(j["labels"][4]["color"], serde_json::json!([0.0, 0.0, 1.0]));
    let bad_csv = tmp("bad-classes.csv");
    std::fs::write(&bad_csv, "5,lung_right\n6;liver\n").unwrap();
    let o = brickcast(&["info", ct, "--labels", seg, "--label-colors", bad_csv.to_str().unwrap()]);
    assert_clean_error(&o, &["bad-classes.csv", "line 2"]);

    let bad = tmp("bad-labels.json");
    std::fs::write(&bad, r#"{"spleen": {"opacity": 0.5}}"#).unwrap();
    let o = brickcast(&[
        "render",
        ct,
        "--labels",
        seg,
        "--label-colors",
        bad.to_str().unwrap(),
        "-o",
        tmp("x.png").to_str().unwrap(),
    ]);
    assert_clean_error(&o, &["bad-labels.json", "no label is named 'spleen'"]);
    let o = brickcast(&["render", ct, "--labels", ct, "-o", tmp("x.png").to_str().unwrap()]);
    assert_clean_error(&o, &["CTChest4.nrrd", "not a label"]);
    let o = brickcast(&["render", ct, "--labels", seg, "--mode", "mip", "-o", tmp("x.png").to_str().unwrap()]);
    assert_clean_error(&o, &["composite blend only"]);
    let o = brickcast(&["render", "--label-mode", "alone", "-o", tmp("x.png").to_str().unwrap()]);
    assert_clean_error(&o, &["--labels"]);
}

/// `view --labels`: the viewer's /api/info lists the segments (as `info
/// --labels` does); bad label input is a clean error before serving.
#[test]
fn view_with_labels_lists_them_in_its_info() {
    use std::io::{Read, Write};
    let (Some(ct), Some(seg)) = (sample("CTChest4.nrrd"), sample("slicer-seg/Segmentation.seg.nrrd")) else {
        return;
    };
    let (ct, seg) = (ct.to_str().unwrap(), seg.to_str().unwrap());
    let (child, url) = view_url(&[ct, "--labels", seg, "--label-mode", "colorize"], &[]);
    let port = url.rsplit_once(':').unwrap().1.split('/').next().unwrap();
    let mut s = std::net::TcpStream::connect(("127.0.0.1", port.parse::<u16>().unwrap())).unwrap();
    write!(s, "GET /api/info HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nConnection: close\r\n\r\n").unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).unwrap();
    stop(child);
    let body = out.split_once("\r\n\r\n").unwrap().1;
    let j: serde_json::Value = serde_json::from_str(body).unwrap();
    let l = &j["labels"];
    assert_eq!(
        (&l["mode"], &l["format"], &l["layers"]),
        (
            &serde_json::json!("colorize"),
            &serde_json::json!("seg.nrrd"),
            &serde_json::json!(1)
        )
    );
    let rows = l["labels"].as_array().unwrap();
    assert_eq!(rows.len(), 7);
    assert_eq!(
        (&rows[4]["name"], &rows[4]["voxels"]),
        (&serde_json::json!("right lung"), &serde_json::json!(34450))
    );
    let o = brickcast(&["view", ct, "--labels", ct, "--no-browser", "--port", "0"]);
    assert_clean_error(&o, &["CTChest4.nrrd", "not a label"]);
    let o = brickcast(&["view", "--label-mode", "alone", "--no-browser", "--port", "0"]);
    assert_clean_error(&o, &["--labels"]);
}
