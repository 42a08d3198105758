//! Movies through ffmpeg: raw 8-bit frames on its standard input
//! (`-f rawvideo -pix_fmt rgb24|rgba -s WxH -r FPS -i -`), one file out.
//!
//! * `.mp4`: H.264 (libx264), yuv420p, which needs even dimensions: odd
//!   ones are padded by one black row or column (and the command says so).
//! * `.webm`: VP9 (libvpx-vp9), yuv420p, or yuva420p with
//!   `--background transparent` (VP9 keeps alpha).
//! * `.gif`: ffmpeg's `palettegen` + `paletteuse`, one palette made from all
//!   frames. Chosen over the `gif` crate, which quantizes each frame on its
//!   own: a palette per frame makes a turntable's colours flicker, costs a
//!   NeuQuant pass per frame, and would be a second encoder path besides
//!   ffmpeg. The price: ffmpeg holds every frame until the palette is made,
//!   so a GIF's frames × size is capped ([`MAX_GIF_BYTES`]).
//!
//! ffmpeg writes to the temporary name it is given (the caller renames it);
//! its error output is collected in a thread (so that it can never block
//! the pipe) and its tail becomes the error message when it fails.

use std::ffi::OsString;
use std::io::{ErrorKind, Read, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::thread::JoinHandle;

use anyhow::{anyhow, bail, Context, Result};

/// The encoder program, looked up on the PATH.
pub const FFMPEG: &str = "ffmpeg";

/// Largest frames × width × height × 4 of a GIF (what ffmpeg holds for the palette).
pub const MAX_GIF_BYTES: u64 = 2 << 30;

/// The error output kept for the message (its last bytes).
const STDERR_KEEP: usize = 8 << 10;

/// A movie container, from the output's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MovieFormat {
    Mp4,
    Webm,
    Gif,
}

impl MovieFormat {
    /// The format `path`'s extension names (case-insensitive), if any.
    pub fn of(path: &Path) -> Option<MovieFormat> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "mp4" => Some(MovieFormat::Mp4),
            "webm" => Some(MovieFormat::Webm),
            "gif" => Some(MovieFormat::Gif),
            _ => None,
        }
    }

    pub fn extension(self) -> &'static str {
        match self {
            MovieFormat::Mp4 => "mp4",
            MovieFormat::Webm => "webm",
            MovieFormat::Gif => "gif",
        }
    }

    /// Whether the format keeps an alpha channel.
    pub fn has_alpha(self) -> bool {
        !matches!(self, MovieFormat::Mp4)
    }

    /// The size of the encoded frames: mp4's yuv420p rounds odd sides up.
    pub fn encoded_size(self, width: usize, height: usize) -> (usize, usize) {
        match self {
            MovieFormat::Mp4 => (width.next_multiple_of(2), height.next_multiple_of(2)),
            _ => (width, height),
        }
    }

    /// ffmpeg's output options for this format (after the input).
    fn output_args(self, width: usize, height: usize, alpha: bool) -> Vec<String> {
        let v = |s: &[&str]| s.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        match self {
            MovieFormat::Mp4 => {
                let mut a = v(&["-c:v", "libx264", "-preset", "medium", "-crf", "18", "-pix_fmt", "yuv420p"]);
                if width % 2 == 1 || height % 2 == 1 {
                    a.extend(v(&["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"]));
                }
                a.extend(v(&["-movflags", "+faststart", "-f", "mp4"]));
                a
            }
            MovieFormat::Webm => {
                let pix = if alpha { "yuva420p" } else { "yuv420p" };
                let mut a = v(&[
                    "-c:v",
                    "libvpx-vp9",
                    "-crf",
                    "32",
                    "-b:v",
                    "0",
                    "-deadline",
                    "good",
                    "-cpu-used",
                    "4",
                ]);
                a.extend(v(&["-row-mt", "1", "-pix_fmt", pix, "-f", "webm"]));
                a
            }
            MovieFormat::Gif => v(&[
                "-vf",
                "split[a][b];[a]palettegen=stats_mode=full[p];[b][p]paletteuse=dither=sierra2_4a",
                "-loop",
                "0",
                "-f",
                "gif",
            ]),
        }
    }
}

/// The one-line error when ffmpeg cannot be started.
fn missing(e: std::io::Error) -> anyhow::Error {
    if e.kind() == ErrorKind::NotFound {
        anyhow!("ffmpeg is not installed (not on the PATH): install ffmpeg (e.g. `apt install ffmpeg`), or use --frames-dir DIR to write numbered PNGs, which needs no encoder")
    } else {
        anyhow!("cannot start ffmpeg: {e}")
    }
}

/// Fails with [`missing`]'s message unless `ffmpeg -version` runs.
pub fn check_ffmpeg() -> Result<()> {
    let status = Command::new(FFMPEG)
        .arg("-version")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .map_err(missing)?;
    if !status.success() {
        bail!("`ffmpeg -version` failed ({status}): is ffmpeg installed correctly?");
    }
    Ok(())
}

/// A running ffmpeg that takes frames of one size.
pub struct Encoder {
    child: Child,
    stdin: Option<ChildStdin>,
    stderr: Option<JoinHandle<Vec<u8>>>,
    frame_bytes: usize,
}

impl Encoder {
    /// Starts ffmpeg writing `format` to `out`, for `width × height` frames
    /// of RGB (or RGBA with `alpha`) bytes at `fps`.
    pub fn spawn(format: MovieFormat, out: &Path, width: usize, height: usize, fps: u32, alpha: bool) -> Result<Encoder> {
        let pix_fmt = if alpha { "rgba" } else { "rgb24" };
        let mut args: Vec<OsString> = [
            "-hide_banner",
            "-loglevel",
            "error",
            "-nostats",
            "-y",
            "-f",
            "rawvideo",
            "-pix_fmt",
            pix_fmt,
        ]
        .iter()
        .map(OsString::from)
        .collect();
        for a in [
            "-s".into(),
            format!("{width}x{height}"),
            "-r".into(),
            fps.to_string(),
            "-i".into(),
            "-".into(),
            "-an".into(),
        ] {
            args.push(a.into());
        }
        args.extend(format.output_args(width, height, alpha).into_iter().map(OsString::from));
        args.push(out.as_os_str().to_owned());
        let mut child = Command::new(FFMPEG)
            .args(&args)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(missing)?;
        let stdin = child.stdin.take();
        let stderr = child.stderr.take().map(|mut e| {
            std::thread::spawn(move || {
                let mut kept = Vec::new();
                let mut buf = [0u8; 4096];
                while let Ok(n @ 1..) = e.read(&mut buf) {
                    kept.extend_from_slice(&buf[..n]);
                    if kept.len() > 2 * STDERR_KEEP {
                        kept.drain(..kept.len() - STDERR_KEEP);
                    }
                }
                kept
            })
        });
        Ok(Encoder {
            child,
            stdin,
            stderr,
            frame_bytes: width * height * if alpha { 4 } else { 3 },
        })
    }

    /// Sends one frame (row-major from the top, RGB or RGBA bytes).
    pub fn write_frame(&mut self, pixels: &[u8]) -> Result<()> {
        if pixels.len() != self.frame_bytes {
            bail!(
                "internal error: a frame of {} bytes, the encoder takes {}",
                pixels.len(),
                self.frame_bytes
            );
        }
        let stdin = self.stdin.as_mut().context("ffmpeg's input is already closed")?;
        match stdin.write_all(pixels) {
            Ok(()) => Ok(()),
            // ffmpeg has gone: its own words say why.
            Err(e) if e.kind() == ErrorKind::BrokenPipe => Err(self.failure("stopped reading frames")),
            Err(e) => Err(anyhow!("writing a frame to ffmpeg: {e}")),
        }
    }

    /// Closes the input and waits for ffmpeg to write the file.
    pub fn finish(mut self) -> Result<()> {
        drop(self.stdin.take());
        let status = self.child.wait().context("waiting for ffmpeg")?;
        if !status.success() {
            return Err(self.failure(&format!("failed ({status})")));
        }
        Ok(())
    }

    /// ffmpeg's exit and the tail of what it said, as one line.
    fn failure(&mut self, what: &str) -> anyhow::Error {
        drop(self.stdin.take());
        let status = self.child.wait().map(|s| format!(" ({s})")).unwrap_or_default();
        let said = self.stderr.take().and_then(|t| t.join().ok()).unwrap_or_default();
        let tail = stderr_tail(&String::from_utf8_lossy(&said));
        let what = if what.starts_with("failed") {
            what.to_string()
        } else {
            format!("{what}{status}")
        };
        if tail.is_empty() {
            anyhow!("ffmpeg {what} without a message")
        } else {
            anyhow!("ffmpeg {what}: {tail}")
        }
    }
}

impl Drop for Encoder {
    /// An encoder dropped on an error path is stopped, so that it writes no
    /// more of the temporary file the caller then removes.
    fn drop(&mut self) {
        if self.stdin.is_some() {
            drop(self.stdin.take());
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

/// The last few non-empty lines of an error output, joined into one line.
pub fn stderr_tail(text: &str) -> String {
    let lines: Vec<&str> = text.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
    let tail = lines[lines.len().saturating_sub(4)..].join(" | ");
    // The end says most (ffmpeg's last words): keep the last 600 characters.
    let n = tail.chars().count();
    if n <= 600 {
        tail
    } else {
        format!("...{}", tail.chars().skip(n - 600).collect::<String>())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_come_from_the_extension() {
        assert_eq!(MovieFormat::of(Path::new("a/turn.MP4")), Some(MovieFormat::Mp4));
        assert_eq!(MovieFormat::of(Path::new("turn.webm")), Some(MovieFormat::Webm));
        assert_eq!(MovieFormat::of(Path::new("turn.gif")), Some(MovieFormat::Gif));
        assert_eq!(MovieFormat::of(Path::new("turn.avi")), None);
        assert_eq!(MovieFormat::of(Path::new("turn")), None);
        assert_eq!(MovieFormat::Mp4.encoded_size(33, 20), (34, 20));
        assert_eq!(MovieFormat::Gif.encoded_size(33, 21), (33, 21));
    }

    #[test]
    fn mp4_pads_odd_sizes_only() {
        let has_pad = |w, h| MovieFormat::Mp4.output_args(w, h, false).iter().any(|a| a.starts_with("pad="));
        assert!(!has_pad(32, 32));
        assert!(has_pad(33, 32));
        assert!(has_pad(32, 31));
        assert!(MovieFormat::Webm.output_args(8, 8, true).contains(&"yuva420p".to_string()));
    }

    #[test]
    fn the_error_tail_is_one_bounded_line() {
        assert_eq!(stderr_tail("\n a \n\nb\nc\nd\ne\n"), "b | c | d | e");
        assert_eq!(stderr_tail(""), "");
        let long = "x".repeat(5000);
        let t = stderr_tail(&long);
        assert!(t.len() <= 610 && t.starts_with("...") && !t.contains('\n'), "{}", t.len());
    }
}
