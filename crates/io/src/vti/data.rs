//! A `.vti` data array's bytes: base64 text decoded as it is read, VTK's
//! binary framing (a header of `header_type` words, then the data: one
//! word giving the byte count, or zlib blocks), and the array streamed to
//! the decoder's sink.
//!
//! VTK's framing (`vtkXMLWriter::WriteBinaryDataInternal`): uncompressed,
//! `[nbytes] data`; compressed, `[nblocks][blocksize][lastblocksize]
//! [csize₀ … csizeₙ₋₁]` then the zlib streams of the blocks, where every
//! block inflates to `blocksize` bytes except the last, which inflates to
//! `lastblocksize` (0: a full block). In base64 the header and the blocks
//! are two separately padded base64 runs; [`Base64`] decodes every
//! 4-character group on its own, so padding in the middle of the text is
//! read as VTK's reader reads it.
//!
//! Invariant: every header word is checked against what the array must hold
//! (the extents × the element size) and against the bytes that are there
//! before anything is allocated or inflated, and each block is inflated
//! through `take(block size)` and must end exactly there, so a lying header
//! or a zlib bomb cannot make us allocate or inflate past the volume.

use std::io::{self, Read};

use crate::compress::inflate_bound;
use crate::sample::Endian;
use crate::stream::{pump, Sink};

/// The framing words: `UInt32` (VTK before 6.3, and version 0.1 files) or `UInt64`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Word {
    U32,
    U64,
}

impl Word {
    pub fn size(self) -> u64 {
        match self {
            Word::U32 => 4,
            Word::U64 => 8,
        }
    }
}

/// How the binary data of an array are framed.
#[derive(Clone, Copy, Debug)]
pub(super) struct Framing {
    pub word: Word,
    pub endian: Endian,
    pub zlib: bool,
}

/// A failed read of an array: what the caller turns into an error naming the file.
#[derive(Debug)]
pub(super) enum DataError {
    Truncated(String),
    Invalid(String),
}

type Result<T> = std::result::Result<T, DataError>;

fn invalid<T>(m: String) -> Result<T> {
    Err(DataError::Invalid(m))
}

/// What the header of an array said, checked.
#[derive(Debug)]
pub(super) enum Body {
    /// `expected` bytes follow.
    Plain,
    /// zlib blocks: their compressed sizes and the uncompressed block size.
    Blocks { sizes: Vec<u64>, block: u64, last: u64 },
}

impl Body {
    /// Bytes of the data after the header as stored (compressed for blocks).
    pub fn stored(&self, expected: u64) -> u64 {
        match self {
            Body::Plain => expected,
            Body::Blocks { sizes, .. } => sizes.iter().sum(),
        }
    }
}

/// Reads and checks the header at the start of `r`. `expected` is the array's
/// size from the extents; `avail` bounds the bytes `r` can still give.
pub(super) fn read_header(r: &mut dyn Read, f: Framing, expected: u64, avail: u64) -> Result<Body> {
    let ws = f.word.size();
    if !f.zlib {
        let n = word(r, f)?;
        if n != expected {
            return invalid(format!("the array holds {n} bytes, its extents need {expected}"));
        }
        if avail < ws || avail - ws < n {
            return Err(DataError::Truncated(format!(
                "the array needs {n} bytes, only {} are there",
                avail.saturating_sub(ws)
            )));
        }
        return Ok(Body::Plain);
    }
    let (n, block, last) = (word(r, f)?, word(r, f)?, word(r, f)?);
    let room = avail.saturating_sub(3 * ws) / ws;
    if n > room {
        return Err(DataError::Truncated(format!(
            "the compression header lists {n} blocks, the data hold at most {room}"
        )));
    }
    if n > 0 && (block == 0 || last > block) {
        return invalid(format!("compression header: block size {block}, last block size {last}"));
    }
    let full = if last == 0 { block } else { last };
    let total = match n {
        0 => Some(0),
        _ => (n - 1).checked_mul(block).and_then(|t| t.checked_add(full)),
    };
    if total != Some(expected) {
        let got = total.map_or("more than 2⁶⁴".to_string(), |t| t.to_string());
        return invalid(format!(
            "the compressed blocks hold {got} bytes ({n} × {block}, last {last}), the extents need {expected}"
        ));
    }
    // n ≤ room: the sizes are in the data, so this allocation is bounded by them.
    let sizes = (0..n).map(|_| word(r, f)).collect::<Result<Vec<u64>>>()?;
    let stored = sizes.iter().try_fold(0u64, |a, &s| a.checked_add(s));
    let left = avail - (3 + n) * ws;
    match stored {
        Some(s) if s <= left => {}
        _ => {
            return Err(DataError::Truncated(format!(
                "the {n} compressed blocks need {} bytes, only {left} are there",
                stored.map_or("more than 2⁶⁴".into(), |s| s.to_string())
            )))
        }
    }
    let want = |i: usize| if i as u64 + 1 == n { full } else { block };
    if let Some(i) = (0..sizes.len()).find(|&i| inflate_bound(sizes[i]) < want(i)) {
        return Err(DataError::Truncated(format!(
            "block {i} has {} compressed bytes, too few to inflate to {}",
            sizes[i],
            want(i)
        )));
    }
    Ok(Body::Blocks { sizes, block, last: full })
}

/// Streams the data after the header (`r` positioned there) to `sink`.
pub(super) fn stream_body(r: &mut dyn Read, body: &Body, expected: u64, sink: &mut Sink<'_>) -> Result<()> {
    let io_err = |e: io::Error| DataError::Invalid(format!("reading the data: {e}"));
    match body {
        Body::Plain => {
            let got = pump(r, expected, sink).map_err(|(e, _)| io_err(e))?;
            if got != expected {
                return Err(DataError::Truncated(format!("the data end after {got} of {expected} bytes")));
            }
        }
        Body::Blocks { sizes, block, last } => {
            for (i, &csize) in sizes.iter().enumerate() {
                let want = if i + 1 == sizes.len() { *last } else { *block };
                let mut take = r.take(csize);
                let mut z = flate2::read::ZlibDecoder::new(&mut take);
                let bad = |e: io::Error| DataError::Invalid(format!("block {i}: corrupt zlib data: {e}"));
                let got = pump(&mut z, want, sink).map_err(|(e, _)| bad(e))?;
                let mut probe = [0u8; 1];
                let more = z.read(&mut probe).map_err(bad)?;
                if got != want || more != 0 {
                    return invalid(format!(
                        "block {i} inflates to {}{} bytes, the header says {want}",
                        got + more as u64,
                        if more != 0 { " or more" } else { "" }
                    ));
                }
                drop(z);
                // Bytes of the block the decoder did not need: skip to the next one.
                io::copy(&mut take, &mut io::sink()).map_err(io_err)?;
            }
        }
    }
    Ok(())
}

fn word(r: &mut dyn Read, f: Framing) -> Result<u64> {
    let mut b = [0u8; 8];
    let n = f.word.size() as usize;
    r.read_exact(&mut b[..n]).map_err(|e| match e.kind() {
        io::ErrorKind::InvalidData => DataError::Invalid(format!("the array's header: {e}")),
        _ => DataError::Truncated("the data end inside the array's header".into()),
    })?;
    if f.endian == Endian::Big {
        b[..n].reverse();
    }
    Ok(u64::from_le_bytes(b))
}

/// Base64 text decoded as it is read, whitespace skipped, each 4-character
/// group decoded on its own (so `=` padding may occur mid-stream, as VTK
/// writes it). Ends at the first byte that is neither base64 nor whitespace
/// (the `<` of `</DataArray>` or `</AppendedData>`), or at the end of the input.
pub(super) struct Base64<R: Read> {
    inner: io::BufReader<R>,
    quad: [u8; 4],
    filled: usize,
    out: [u8; 3],
    have: usize,
    used: usize,
    done: bool,
}

/// Per byte: its 6-bit value, or one of these classes.
const WS: u8 = 0xfe;
const PAD: u8 = 0xfd;
const STOP: u8 = 0xff;
const TABLE: [u8; 256] = {
    let mut t = [STOP; 256];
    let mut i = 0;
    while i < 64 {
        t[b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/"[i] as usize] = i as u8;
        i += 1;
    }
    t[b' ' as usize] = WS;
    t[b'\n' as usize] = WS;
    t[b'\r' as usize] = WS;
    t[b'\t' as usize] = WS;
    t[b'=' as usize] = PAD;
    t
};

fn bad_base64(m: &str) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, m.to_string())
}

impl<R: Read> Base64<R> {
    pub fn new(r: R) -> Self {
        Base64 {
            inner: io::BufReader::with_capacity(1 << 16, r),
            quad: [0; 4],
            filled: 0,
            out: [0; 3],
            have: 0,
            used: 0,
            done: false,
        }
    }

    /// Decodes the full group in `quad` into `out`.
    fn decode_quad(&mut self) -> io::Result<()> {
        let q = self.quad;
        let pad = q.iter().rev().take_while(|&&c| c == PAD).count();
        if pad > 2 || q[..4 - pad].contains(&PAD) {
            return Err(bad_base64("misplaced '=' in base64 text"));
        }
        let bits = q[..4 - pad].iter().fold(0u32, |b, &d| b << 6 | d as u32) << (6 * pad as u32);
        self.out = [(bits >> 16) as u8, (bits >> 8) as u8, bits as u8];
        self.have = 3 - pad;
        self.used = 0;
        Ok(())
    }

    /// Reads input until a group is decoded (true) or the text ends (false).
    fn next_group(&mut self) -> io::Result<bool> {
        use std::io::BufRead;
        while !self.done {
            let chunk = self.inner.fill_buf()?;
            let (mut consumed, mut complete, mut stop) = (0, false, chunk.is_empty());
            for &c in chunk {
                consumed += 1;
                match TABLE[c as usize] {
                    WS => {}
                    STOP => {
                        stop = true;
                        break;
                    }
                    v => {
                        self.quad[self.filled] = v;
                        self.filled += 1;
                        if self.filled == 4 {
                            self.filled = 0;
                            complete = true;
                            break;
                        }
                    }
                }
            }
            self.inner.consume(consumed);
            if complete {
                self.decode_quad()?;
                return Ok(true);
            }
            if stop {
                self.done = true;
                if self.filled != 0 {
                    return Err(bad_base64("base64 text ends inside a 4-character group"));
                }
            }
        }
        Ok(false)
    }
}

impl<R: Read> Read for Base64<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let mut n = 0;
        while n < buf.len() {
            if self.used == self.have && !self.next_group()? {
                break;
            }
            let k = (self.have - self.used).min(buf.len() - n);
            buf[n..n + k].copy_from_slice(&self.out[self.used..self.used + k]);
            self.used += k;
            n += k;
        }
        Ok(n)
    }
}

/// Most bytes `chars` characters of base64 can decode to.
pub(super) fn base64_bound(chars: u64) -> u64 {
    chars / 4 * 3
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b64(text: &str) -> io::Result<Vec<u8>> {
        let mut out = Vec::new();
        Base64::new(text.as_bytes()).read_to_end(&mut out)?;
        Ok(out)
    }

    #[test]
    fn base64_groups_padding_and_whitespace() {
        assert_eq!(b64("aGVsbG8=").unwrap(), b"hello");
        // Two padded runs back to back (VTK's compressed header, then data).
        assert_eq!(b64("aGk=\n  d29ybGQ=").unwrap(), b"hiworld");
        assert_eq!(b64("  YQ== </DataArray>").unwrap(), b"a");
        assert!(b64("YQ=").is_err());
        assert!(b64("Y=Q=").is_err());
        assert!(b64("Y===").is_err());
    }

    fn framing(word: Word, zlib: bool) -> Framing {
        Framing {
            word,
            endian: Endian::Little,
            zlib,
        }
    }

    #[test]
    fn headers_are_checked_before_allocation() {
        let f = framing(Word::U64, true);
        // A billion blocks in a few bytes.
        let mut h: Vec<u8> = [1u64 << 30, 4, 4].iter().flat_map(|w| w.to_le_bytes()).collect();
        h.extend([0u8; 16]);
        let r = read_header(&mut &h[..], f, 4 << 30, h.len() as u64);
        assert!(matches!(r, Err(DataError::Truncated(ref m)) if m.contains("blocks")), "{r:?}");
        // Sizes that do not add up to the extents.
        let h: Vec<u8> = [2u64, 8, 3, 10, 10].iter().flat_map(|w| w.to_le_bytes()).collect();
        assert!(matches!(read_header(&mut &h[..], f, 12, 100), Err(DataError::Invalid(_))));
        // last block larger than a block.
        let h: Vec<u8> = [1u64, 8, 9, 10].iter().flat_map(|w| w.to_le_bytes()).collect();
        assert!(matches!(read_header(&mut &h[..], f, 9, 100), Err(DataError::Invalid(_))));
        // Compressed sizes beyond the data.
        let h: Vec<u8> = [1u64, 8, 0, 1000].iter().flat_map(|w| w.to_le_bytes()).collect();
        assert!(matches!(read_header(&mut &h[..], f, 8, 100), Err(DataError::Truncated(_))));
        // Uncompressed: a byte count other than the extents', or beyond the data.
        let f = framing(Word::U32, false);
        assert!(matches!(
            read_header(&mut &16u32.to_le_bytes()[..], f, 8, 100),
            Err(DataError::Invalid(_))
        ));
        assert!(matches!(
            read_header(&mut &8u32.to_le_bytes()[..], f, 8, 10),
            Err(DataError::Truncated(_))
        ));
        assert!(matches!(read_header(&mut &[1u8, 0][..], f, 8, 10), Err(DataError::Truncated(_))));
    }
}
