//! `brickcast orbit` (movies through ffmpeg, numbered PNGs) and the PNG
//! stills with alpha or 16 bits per channel.
//!
//! Tests that need ffmpeg skip with a message where it is missing, except
//! under CI (`CI` set), which installs it (`.ci/run`): there they fail.

use std::path::Path;
use std::process::{Command, Output};

use super::{assert_clean_error, brickcast, stderr, tmp};

/// Whether ffmpeg and ffprobe run; false (with a message) where they are
/// missing off CI; a failure where they are missing on CI.
fn have_ffmpeg(test: &str) -> bool {
    let runs = |p: &str| Command::new(p).arg("-version").output().is_ok_and(|o| o.status.success());
    if runs("ffmpeg") && runs("ffprobe") {
        return true;
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "{test}: ffmpeg/ffprobe missing on CI (.ci/run installs them)"
    );
    eprintln!("SKIPPED {test}: ffmpeg/ffprobe not installed (apt install ffmpeg)");
    false
}

/// `(frames, width, height)` of a movie's video stream, counted by ffprobe.
fn probe(path: &Path) -> (u32, u32, u32) {
    let o = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args([
            "-show_entries",
            "stream=nb_read_frames,width,height",
            "-of",
            "default=noprint_wrappers=1",
        ])
        .arg(path)
        .output()
        .expect("run ffprobe");
    assert!(o.status.success(), "ffprobe {}: {}", path.display(), stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    let field = |k: &str| -> u32 {
        text.lines()
            .find_map(|l| l.strip_prefix(&format!("{k}=")))
            .and_then(|v| v.trim().parse().ok())
            .unwrap_or_else(|| panic!("no {k} in ffprobe's output: {text}"))
    };
    (field("nb_read_frames"), field("width"), field("height"))
}

/// Files in `dir` whose names start with `prefix` (temporary leftovers).
fn files_starting(dir: &Path, prefix: &str) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(prefix))
                .collect()
        })
        .unwrap_or_default()
}

fn orbit(extra: &[&str]) -> Output {
    orbit_with_path(None, extra)
}

/// `brickcast orbit` of the 32³ phantom, with `PATH` replaced when given.
fn orbit_with_path(path: Option<&str>, extra: &[&str]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_brickcast"));
    c.args(["orbit", "--phantom-size", "32,32,32"]).args(extra);
    if let Some(p) = path {
        c.env("PATH", p);
    }
    c.output().expect("run brickcast orbit")
}

#[test]
fn orbit_movies_have_the_frames_and_size_asked_for() {
    if !have_ffmpeg("orbit_movies_have_the_frames_and_size_asked_for") {
        return;
    }
    // mp4 pads an odd size to even (and says so); gif and webm keep it.
    for (name, size, frames, expect) in [
        ("turn.mp4", "32x24", "9", (9, 32, 24)),
        ("odd.mp4", "33x21", "5", (5, 34, 22)),
        ("turn.gif", "33x21", "7", (7, 33, 21)),
        ("turn.webm", "20x20", "6", (6, 20, 20)),
    ] {
        let out = tmp(&format!("orbit-{name}"));
        let o = orbit(&["--size", size, "--frames", frames, "--elevation", "20", "-o", out.to_str().unwrap()]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        assert_eq!(probe(&out), expect, "{name}");
        let e = stderr(&o);
        assert!(
            e.contains(&format!("frames {frames}, total")) && e.contains("ms/frame"),
            "{name}: {e}"
        );
        assert_eq!(name == "odd.mp4", e.contains("padded to 34x22"), "{name}: {e}");
        let leftovers = files_starting(out.parent().unwrap(), &format!("orbit-{name}."));
        assert!(leftovers.is_empty(), "{leftovers:?}");
    }
}

#[test]
fn camera_path_sets_the_frame_count_and_a_transparent_webm_keeps_alpha() {
    if !have_ffmpeg("camera_path_sets_the_frame_count_and_a_transparent_webm_keeps_alpha") {
        return;
    }
    let path = tmp("spin.json");
    std::fs::write(&path, r#"[{"frame": 0, "azimuth": 0}, {"frame": 10, "azimuth": 720, "zoom": 1.5}]"#).unwrap();
    let out = tmp("spin.webm");
    let p = path.to_str().unwrap();
    let args = ["--size", "16x16", "--camera-path", p, "--background", "transparent"];
    assert!(!orbit(&args).status.success(), "orbit needs -o or --frames-dir");
    let o = orbit(&[&args[..], &["-o", out.to_str().unwrap()]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(probe(&out).0, 11);
    // VP9 with alpha: ffprobe shows the alpha_mode tag.
    let o = Command::new("ffprobe")
        .args(["-v", "error", "-show_streams"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&o.stdout).to_lowercase().contains("alpha_mode=1"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    // mp4 has no alpha: refused before anything is rendered.
    let o = orbit(&[
        "--size",
        "16x16",
        "--background",
        "transparent",
        "-o",
        tmp("alpha.mp4").to_str().unwrap(),
    ]);
    assert_clean_error(&o, &["no alpha", ".webm"]);
}

#[test]
fn frames_dir_writes_numbered_pngs_without_an_encoder() {
    let dir = tmp("orbit-frames");
    let _ = std::fs::remove_dir_all(&dir);
    // No ffmpeg on the PATH: PNG frames need none.
    let d = dir.to_str().unwrap();
    let frames = [
        "--size",
        "12x10",
        "--frames",
        "4",
        "--bit-depth",
        "16",
        "--background",
        "transparent",
    ];
    let o = orbit_with_path(Some(""), &[&frames[..], &["--frames-dir", d]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let mut names = files_starting(&dir, "frame-");
    names.sort();
    assert_eq!(names, ["frame-00000.png", "frame-00001.png", "frame-00002.png", "frame-00003.png"]);
    let (info, _) = read_png(&dir.join("frame-00002.png"));
    assert_eq!((info.width, info.height), (12, 10));
    assert_eq!((info.color_type, info.bit_depth), (png::ColorType::Rgba, png::BitDepth::Sixteen));
    // The frames differ: the camera turns.
    assert_ne!(
        std::fs::read(dir.join("frame-00000.png")).unwrap(),
        std::fs::read(dir.join("frame-00001.png")).unwrap()
    );
}

#[test]
fn missing_ffmpeg_is_one_line_naming_the_fix() {
    let out = tmp("noffmpeg.mp4");
    let o = orbit_with_path(Some(""), &["--size", "8x8", "--frames", "2", "-o", out.to_str().unwrap()]);
    assert_clean_error(&o, &["install ffmpeg", "--frames-dir"]);
    assert_eq!(stderr(&o).trim().lines().count(), 1, "{}", stderr(&o));
    assert!(!out.exists());
}

#[test]
#[cfg(unix)]
fn an_encoder_failure_reports_its_words_and_leaves_nothing_behind() {
    use std::os::unix::fs::PermissionsExt;
    // A stand-in ffmpeg that answers -version, reads a little and fails.
    let bin = tmp("fake-ffmpeg-bin");
    std::fs::create_dir_all(&bin).unwrap();
    let fake = bin.join("ffmpeg");
    std::fs::write(
        &fake,
        "#!/bin/sh\n[ \"$1\" = -version ] && exit 0\nhead -c 100 >/dev/null\necho 'Unknown encoder libx264' >&2\nexit 1\n",
    )
    .unwrap();
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    let dir = tmp("fake-ffmpeg-out");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("broken.mp4");
    let path = format!("{}:/usr/bin:/bin", bin.display());
    let o = orbit_with_path(Some(&path), &["--size", "64x64", "--frames", "3", "-o", out.to_str().unwrap()]);
    assert_clean_error(&o, &["ffmpeg", "Unknown encoder libx264"]);
    assert!(!out.exists());
    assert_eq!(files_starting(&dir, "broken"), Vec::<String>::new());
}

#[test]
fn bad_orbit_options_are_one_line_errors() {
    let path = tmp("bad-path.json");
    let cases: [(&str, &[&str]); 4] = [
        (r#"[{"frame": 0, "azimut": 10}]"#, &["bad-path.json", "azimut"]),
        (r#"[{"frame": 4}, {"frame": 2}]"#, &["bad-path.json", "strictly increase"]),
        (r#"[{"frame": 0, "zoom": -2}]"#, &["bad-path.json", "zoom"]),
        ("not json", &["bad-path.json", "json"]),
    ];
    for (text, needles) in cases {
        std::fs::write(&path, text).unwrap();
        let o = orbit(&[
            "--size",
            "8x8",
            "--camera-path",
            path.to_str().unwrap(),
            "--frames-dir",
            tmp("bad-path-frames").to_str().unwrap(),
        ]);
        assert_clean_error(&o, needles);
        assert_eq!(stderr(&o).trim().lines().count(), 1, "{text}: {}", stderr(&o));
    }
    let o = orbit(&["--frames", "0", "-o", tmp("zero.gif").to_str().unwrap()]);
    assert_clean_error(&o, &["--frames", "0"]);
    let o = orbit(&["-o", tmp("turn.avi").to_str().unwrap()]);
    assert_clean_error(&o, &[".mp4", "--frames-dir"]);
    let o = orbit(&["--bit-depth", "16", "-o", tmp("deep.mp4").to_str().unwrap()]);
    assert_clean_error(&o, &["--bit-depth 16", "--frames-dir"]);
}

fn read_png(path: &Path) -> (png::OutputInfo, Vec<u8>) {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut reader = png::Decoder::new(file).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (info, buf)
}

fn render_png(name: &str, extra: &[&str]) -> (png::OutputInfo, Vec<u8>) {
    let out = tmp(name);
    let mut args = vec![
        "render",
        "--phantom-size",
        "64,64,64",
        "--size",
        "40x40",
        "--ert",
        "1",
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    let o = brickcast(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    read_png(&out)
}

#[test]
fn transparent_png_has_the_opacity_as_alpha_and_straight_colour() {
    let (info, rgba) = render_png("alpha.png", &["--background", "transparent"]);
    assert_eq!(info.color_type, png::ColorType::Rgba);
    let (_, rgb) = render_png("alpha-black.png", &[]);
    // A corner ray misses the phantom: nothing, alpha 0.
    assert_eq!(&rgba[0..4], &[0, 0, 0, 0]);
    // The bone in the middle is opaque.
    let centre = (20 * 40 + 20) * 4;
    assert_eq!(rgba[centre + 3], 255, "{:?}", &rgba[centre..centre + 4]);
    // Straight colour over black is the opaque render, to rounding: colour
    // and alpha each round by half a step (≤ 0.5 + 0.5 after the product),
    // the opaque render by another half. A shaded colour brighter than its
    // alpha (specular light) is clipped to white: min(colour, alpha).
    for (p, q) in rgba.chunks(4).zip(rgb.chunks(3)) {
        let a = p[3] as f64 / 255.0;
        for c in 0..3 {
            let over = p[c] as f64 * a;
            let want = (q[c] as f64).min(p[3] as f64);
            assert!((over - want).abs() <= 1.5, "{p:?} over black vs {q:?}");
        }
    }
}

#[test]
fn sixteen_bit_png_rounds_to_the_eight_bit_one() {
    for (name, extra) in [("rgb", &[][..]), ("rgba", &["--background", "transparent"][..])] {
        let (i8_, v8) = render_png(&format!("depth8-{name}.png"), extra);
        let mut args = extra.to_vec();
        args.extend(["--bit-depth", "16"]);
        let (i16_, v16) = render_png(&format!("depth16-{name}.png"), &args);
        assert_eq!((i8_.color_type, i16_.bit_depth), (i16_.color_type, png::BitDepth::Sixteen));
        let rounded: Vec<u8> = v16
            .chunks(2)
            .map(|b| ((u16::from_be_bytes([b[0], b[1]]) as u32 + 128) / 257) as u8)
            .collect();
        assert_eq!(rounded, v8, "{name}");
        // 16 bits carry more than 8: some value is not a multiple of 257.
        assert!(v16.chunks(2).any(|b| u16::from_be_bytes([b[0], b[1]]) % 257 != 0), "{name}");
    }
}
