//! The `brickcast` binary end to end: the default render, info --json, and
//! bad input — each bad input a clear one-line error and a non-zero exit,
//! never a panic.

use std::path::PathBuf;
use std::process::{Command, Output};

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
