//! Compressed sample data: the one gzip reader and the zlib test every
//! loader shares, and the bound on what deflate can make of a file.
//!
//! Invariant (the paper's volumes are 0.5–1.5 GB; a header must not make us
//! allocate more than the file could hold): every loader checks the size a
//! header promises against [`inflate_bound`] of the compressed bytes before
//! it allocates, and reads through [`Gzip`] with a length limit, so a gzip
//! bomb cannot inflate past the volume the header describes.

use std::io::{self, BufRead, Read};

use flate2::bufread::GzDecoder;

/// Largest output deflate produces per compressed byte (RFC 1951 limit,
/// rounded up), used to refuse headers that promise more than a `.gz` holds.
pub(crate) const DEFLATE_MAX_RATIO: u64 = 1032;

/// Slack for the gzip/zlib framing and a stored block's header: a tiny
/// compressed file may hold a little more than the ratio says.
const FRAMING_SLACK: u64 = 4096;

/// Most bytes `compressed` bytes of gzip or zlib data can inflate to.
pub(crate) fn inflate_bound(compressed: u64) -> u64 {
    compressed.saturating_mul(DEFLATE_MAX_RATIO).saturating_add(FRAMING_SLACK)
}

/// Whether `head` starts a gzip member (RFC 1952 magic).
pub(crate) fn is_gzip(head: &[u8]) -> bool {
    head.starts_with(&[0x1f, 0x8b])
}

/// Whether `head` starts a zlib stream (RFC 1950: deflate method, and the
/// header's check bits make the first two bytes a multiple of 31). Teem
/// writes gzip; some NRRD writers wrap the deflate stream in zlib instead.
pub(crate) fn is_zlib(head: &[u8]) -> bool {
    head.len() >= 2 && head[0] == 0x78 && (u16::from(head[0]) << 8 | u16::from(head[1])) % 31 == 0
}

/// Concatenated gzip members read as one stream (RFC 1952 §2.2). Each
/// member's CRC and length are checked; bytes after the last member that do
/// not start another one are ignored, as zlib's `gzread` (and so teem) does,
/// and reported by [`Gzip::trailing_junk`].
pub(crate) struct Gzip<R: BufRead> {
    dec: Option<GzDecoder<R>>,
    junk: bool,
}

impl<R: BufRead> Gzip<R> {
    pub(crate) fn new(input: R) -> Self {
        Gzip {
            dec: Some(GzDecoder::new(input)),
            junk: false,
        }
    }

    /// Bytes that were not a gzip member followed the last member.
    pub(crate) fn trailing_junk(&self) -> bool {
        self.junk
    }
}

impl<R: BufRead> Read for Gzip<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        loop {
            let Some(dec) = self.dec.as_mut() else { return Ok(0) };
            let n = dec.read(buf)?;
            if n > 0 || buf.is_empty() {
                return Ok(n);
            }
            // This member ended, verified. Another one may follow.
            let Some(dec) = self.dec.take() else { return Ok(0) };
            let mut input = dec.into_inner();
            let rest = input.fill_buf()?;
            if is_gzip(rest) {
                self.dec = Some(GzDecoder::new(input));
            } else {
                self.junk = !rest.is_empty();
                return Ok(0);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use std::io::Write;

    use super::*;

    fn gzip(data: &[u8]) -> Vec<u8> {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        e.write_all(data).unwrap();
        e.finish().unwrap()
    }

    #[test]
    fn members_are_one_stream_and_junk_is_flagged() {
        let two = [gzip(b"hello "), gzip(b"world")].concat();
        let mut out = String::new();
        let mut r = Gzip::new(&two[..]);
        r.read_to_string(&mut out).unwrap();
        assert_eq!((out.as_str(), r.trailing_junk()), ("hello world", false));
        let junk = [gzip(b"abc"), b"xyz".to_vec()].concat();
        let mut r = Gzip::new(&junk[..]);
        out.clear();
        r.read_to_string(&mut out).unwrap();
        assert_eq!((out.as_str(), r.trailing_junk()), ("abc", true));
    }

    #[test]
    fn magic_tests_tell_gzip_from_zlib() {
        assert!(is_gzip(&gzip(b"x")));
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
        z.write_all(b"x").unwrap();
        let z = z.finish().unwrap();
        assert!(is_zlib(&z) && !is_gzip(&z));
        assert!(!is_zlib(b"x") && !is_zlib(b"NRRD"));
    }
}
