//! NRRD data: the file holding the samples (attached or detached), and
//! every encoding streamed or decoded to sample bytes. Raw and gzip data are
//! streamed in chunks; gzip and zlib are inflated through `take(expected)`
//! plus a one-byte probe, so a bomb cannot inflate past the header's volume.
//! ASCII and hex text is read whole and decoded (a text volume is small).

use std::fs::File;
use std::io::{self, BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use flate2::bufread::ZlibDecoder;

use super::header::{Encoding, Header};
use crate::compress::{inflate_bound, is_zlib, Gzip};
use crate::error::{Error, ErrorKind};
use crate::sample::{check_span, decode_ascii, DType, TextError};
use crate::stream::{self, stream_span, Sink};

/// The file holding the samples: the header file itself, or a detached one.
pub(super) struct DataSource {
    path: PathBuf,
    /// The header that named this file (detached data only).
    header: Option<PathBuf>,
}

impl DataSource {
    pub(super) fn attached(path: &Path) -> Self {
        DataSource {
            path: path.to_path_buf(),
            header: None,
        }
    }

    pub(super) fn detached(header: &Path, name: &str) -> Result<Self, Error> {
        let p = Path::new(name);
        let path = if p.is_absolute() {
            p.to_path_buf()
        } else {
            header.parent().unwrap_or(Path::new(".")).join(p)
        };
        if !path.is_file() {
            return Err(Error::invalid(
                header,
                format!("'data file: {name}' does not exist ({})", path.display()),
            ));
        }
        Ok(DataSource {
            path,
            header: Some(header.to_path_buf()),
        })
    }

    /// Appends which header named this file, for error messages.
    fn ctx(&self, msg: String) -> String {
        match &self.header {
            Some(h) => format!("{msg} (data file of {})", h.display()),
            None => msg,
        }
    }

    fn truncated(&self, msg: String) -> Error {
        Error::truncated(&self.path, self.ctx(msg))
    }

    fn invalid(&self, msg: String) -> Error {
        Error::invalid(&self.path, self.ctx(msg))
    }

    fn io(&self, e: io::Error) -> Error {
        Error::io(&self.path, e)
    }

    /// Opens the data file at `base` and skips `line skip` lines; returns the
    /// reader, where the data (or the byte skip before it) starts, and the
    /// file's length.
    fn open(&self, h: &Header, base: u64) -> Result<(BufReader<File>, u64, u64), Error> {
        let file_len = std::fs::metadata(&self.path).map_err(|e| self.io(e))?.len();
        let mut file = File::open(&self.path).map_err(|e| self.io(e))?;
        file.seek(SeekFrom::Start(base)).map_err(|e| self.io(e))?;
        let mut r = BufReader::new(file);
        let skipped = skip_lines(&mut r, h.line_skip).map_err(|e| self.io(e))?;
        let Some(skipped) = skipped else {
            return Err(self.truncated(format!("'line skip: {}' passes the end of the file", h.line_skip)));
        };
        Ok((r, base + skipped, file_len))
    }

    /// Samples to allocate before streaming: all of them for raw data (its
    /// span is checked against the file size first), at most what the
    /// compressed bytes could inflate to for gzip (the buffer grows if the
    /// ratio is real), so a lying header cannot size the allocation.
    pub(super) fn reserve(&self, h: &Header, base: u64, voxels: usize) -> Result<usize, Error> {
        if h.encoding != Encoding::Gzip {
            return Ok(voxels);
        }
        let file_len = std::fs::metadata(&self.path).map_err(|e| self.io(e))?.len();
        let bound = inflate_bound(file_len.saturating_sub(base)) / h.dtype.size() as u64;
        Ok(voxels.min(usize::try_from(bound).unwrap_or(usize::MAX)))
    }

    /// Streams exactly `expected` sample bytes, in file byte order (ASCII:
    /// little-endian), starting at `base` (+ line skip, + byte skip), to `sink`.
    pub(super) fn stream(&self, h: &Header, base: u64, expected: u64, notes: &mut Vec<String>, sink: &mut Sink<'_>) -> Result<(), Error> {
        let (r, start, file_len) = self.open(h, base)?;
        let what = || format!("sizes {:?} of {}", h.sizes, h.dtype.name());
        match h.encoding {
            Encoding::Raw => {
                drop(r);
                let start = if h.byte_skip == -1 {
                    // The data are the last `expected` bytes of the file.
                    if expected > file_len - start {
                        return Err(self.truncated(format!(
                            "{} need {expected} bytes, but only {} follow the header ({file_len} bytes in all)",
                            what(),
                            file_len - start
                        )));
                    }
                    file_len - expected
                } else {
                    start.saturating_add(h.byte_skip as u64)
                };
                check_span(&self.path, start, expected, file_len, what).map_err(|e| match e.kind {
                    ErrorKind::Truncated(m) => self.truncated(m),
                    kind => Error { kind, ..e },
                })?;
                let trailing = file_len - start - expected;
                if trailing > 0 {
                    notes.push(format!("{trailing} bytes after the data were ignored"));
                }
                stream_span(&self.path, start, expected, sink)
            }
            Encoding::Gzip => self.stream_gzip(r, h.byte_skip as u64, expected, notes, sink),
            Encoding::Ascii | Encoding::Hex => {
                // `load` decodes text once itself; this keeps every encoding streamable.
                drop(r);
                let bytes = self.read_text(h, base, expected)?;
                stream::feed(&bytes, sink);
                Ok(())
            }
        }
    }

    /// Reads ASCII or hex data whole and decodes it to exactly `expected`
    /// bytes (little-endian for ASCII, the header's byte order for hex).
    pub(super) fn read_text(&self, h: &Header, base: u64, expected: u64) -> Result<Vec<u8>, Error> {
        let (mut r, _, _) = self.open(h, base)?;
        let mut text = Vec::new();
        // Bounded by the real file size.
        r.read_to_end(&mut text).map_err(|e| self.io(e))?;
        let text = text.get(h.byte_skip as usize..).unwrap_or(&[]);
        if h.encoding == Encoding::Ascii {
            self.decode_ascii(text, h.dtype, expected)
        } else {
            self.decode_hex(text, expected)
        }
    }

    /// Decompresses exactly `expected` bytes (plus a one-byte probe) to
    /// `sink`, so a bomb cannot make us inflate more than the header's
    /// volume, and checks the length is exact.
    fn stream_gzip(
        &self,
        mut r: BufReader<File>,
        byte_skip: u64,
        expected: u64,
        notes: &mut Vec<String>,
        sink: &mut Sink<'_>,
    ) -> Result<(), Error> {
        let head = r.fill_buf().map_err(|e| self.io(e))?;
        if head.len() < 2 {
            return Err(self.truncated("the compressed data are missing or empty".into()));
        }
        if is_zlib(head) {
            return self.inflate(&mut ZlibDecoder::new(r), byte_skip, expected, sink);
        }
        let mut members = Gzip::new(r);
        self.inflate(&mut members, byte_skip, expected, sink)?;
        if members.trailing_junk() {
            notes.push("bytes after the last gzip member were ignored".into());
        }
        Ok(())
    }

    /// Skips `byte_skip` decompressed bytes, then streams exactly `expected`.
    fn inflate(&self, dec: &mut impl Read, byte_skip: u64, expected: u64, sink: &mut Sink<'_>) -> Result<(), Error> {
        let describe = |e: io::Error, got: u64| -> Error {
            match e.kind() {
                io::ErrorKind::UnexpectedEof => self.truncated(format!(
                    "the compressed stream ends early: {got} bytes decompressed, header promises {expected}"
                )),
                io::ErrorKind::InvalidInput | io::ErrorKind::InvalidData => {
                    self.invalid(format!("the compressed data are corrupt after {got} bytes: {e}"))
                }
                _ => self.io(e),
            }
        };
        if byte_skip > 0 {
            let skipped = io::copy(&mut dec.take(byte_skip), &mut io::sink()).map_err(|e| describe(e, 0))?;
            if skipped < byte_skip {
                return Err(self.truncated(format!(
                    "the data decompress to {skipped} bytes, fewer than 'byte skip: {byte_skip}'"
                )));
            }
        }
        let got = stream::pump(dec, expected, sink).map_err(|(e, got)| describe(e, got))?;
        if got < expected {
            return Err(self.truncated(format!("the compressed data decompress to {got} bytes, header promises {expected}")));
        }
        // One more byte tells "exactly as promised" from "more than promised"
        // without allocating for the excess; it also reads and checks the
        // stream's trailer (CRC and length).
        let mut probe = [0u8; 1];
        match dec.read(&mut probe) {
            Ok(0) => Ok(()),
            Ok(_) => Err(self.invalid(format!(
                "the compressed data decompress to more than the {expected} bytes the header promises"
            ))),
            Err(e) => Err(describe(e, got)),
        }
    }

    /// Whitespace- or comma-separated numbers, converted to little-endian
    /// bytes of `dtype` so the shared decoder applies.
    fn decode_ascii(&self, text: &[u8], dtype: DType, expected: u64) -> Result<Vec<u8>, Error> {
        decode_ascii(text, dtype, expected).map_err(|e| match e {
            TextError::Truncated(m) => self.truncated(m),
            TextError::Invalid(m) => self.invalid(m),
        })
    }

    /// Two hex digits per byte, whitespace ignored.
    fn decode_hex(&self, text: &[u8], expected: u64) -> Result<Vec<u8>, Error> {
        if (text.len() as u64) < expected.saturating_mul(2) {
            return Err(self.truncated(format!(
                "{} bytes of hex text cannot hold the {expected} bytes the header promises",
                text.len()
            )));
        }
        let mut out = Vec::with_capacity(expected as usize);
        let mut high: Option<u8> = None;
        for (i, &c) in text.iter().enumerate() {
            if c.is_ascii_whitespace() {
                continue;
            }
            let nibble = (c as char).to_digit(16).ok_or_else(|| {
                self.invalid(format!(
                    "byte {i} of the hex data is '{}', not a hex digit",
                    (c as char).escape_debug()
                ))
            })? as u8;
            match high.take() {
                None => high = Some(nibble),
                Some(h) => {
                    if out.len() as u64 == expected {
                        return Err(self.invalid(format!("the hex data hold more than the {expected} bytes the header promises")));
                    }
                    out.push(h << 4 | nibble);
                }
            }
        }
        if (out.len() as u64) < expected || high.is_some() {
            return Err(self.truncated(format!("the hex data hold {} bytes, header promises {expected}", out.len())));
        }
        Ok(out)
    }
}

/// Skips `n` lines; returns the bytes skipped, or None if the input ends
/// first. Never buffers more than one read's worth, however long a line.
fn skip_lines(r: &mut impl BufRead, n: u64) -> io::Result<Option<u64>> {
    let mut skipped = 0u64;
    let mut left = n;
    while left > 0 {
        let buf = r.fill_buf()?;
        if buf.is_empty() {
            return Ok(None);
        }
        let used = match buf.iter().position(|&b| b == b'\n') {
            Some(i) => {
                left -= 1;
                i + 1
            }
            None => buf.len(),
        };
        r.consume(used);
        skipped += used as u64;
    }
    Ok(Some(skipped))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn skip_lines_counts_bytes() {
        let mut r = io::Cursor::new(b"ab\ncd\nrest".to_vec());
        assert_eq!(skip_lines(&mut r, 2).unwrap(), Some(6));
        let mut r = io::Cursor::new(b"ab\n".to_vec());
        assert_eq!(skip_lines(&mut r, 2).unwrap(), None);
    }
}
