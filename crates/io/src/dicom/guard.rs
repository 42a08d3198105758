//! Element-length guard, run on every file before dicom-object reads it.
//!
//! Invariant: a file passes only if no element, item or value in it claims
//! more bytes than the file has left after its header. dicom-object reserves
//! and zero-fills a buffer of the claimed length *before* reading a value, so
//! without this check a 674-byte file (pydicom's `UN_sequence.dcm`, whose
//! undefined-length UN element dicom-rs parses with the wrong VR encoding)
//! makes it allocate 3.6 GB. The walk uses dicom-rs's own lazy token reader,
//! so it sees the lengths exactly as the full read will; values are skipped,
//! never loaded, so the guard allocates nothing sized by the file.
//!
//! The Deflated Explicit VR Little Endian syntax's data set is inflated
//! (bounded) and walked as dicom-object will see it: its lengths bound the
//! inflated stream, not the file.

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

use dicom_dictionary_std::tags;
use dicom_encoding::TransferSyntaxIndex;
use dicom_transfer_syntax_registry::TransferSyntaxRegistry;

const DEFLATED: [&str; 2] = ["1.2.840.10008.1.2.1.99", "1.2.840.10008.1.2.8.1"];

/// A length that runs past the end of the file.
#[derive(Debug)]
pub(crate) struct Overrun {
    /// The overrun is in the pixel data: the header before it is sound, the
    /// file is truncated.
    pub in_pixel_data: bool,
    pub message: String,
}

impl From<String> for Overrun {
    fn from(message: String) -> Self {
        Overrun {
            in_pixel_data: false,
            message,
        }
    }
}

/// Checks the claimed lengths of every element of the DICOM file at `path`.
/// `Ok` also for files that are not DICOM at all: dicom-object rejects those
/// without reading any value. `Ok(Some(end))`: the data set ends at byte
/// `end` and trailing padding follows (see [`padding_start`]); read the file
/// only up to there ([`open`]).
pub(crate) fn check_lengths(path: &Path) -> Result<Option<u64>, Overrun> {
    let mut f = File::open(path).map_err(|e| e.to_string())?;
    let file_len = f.metadata().map_err(|e| e.to_string())?.len();
    let mut head = [0u8; 132];
    let n = read_up_to(&mut f, &mut head).map_err(|e| e.to_string())?;
    // Where dicom-object finds the meta group (see its `detect_preamble`).
    let meta_start = if n >= 132 && &head[128..132] == b"DICM" {
        132
    } else if n >= 4 && &head[..4] == b"DICM" {
        4
    } else {
        return Ok(None);
    };
    let (ts_uid, data_start) = walk_meta(&mut f, meta_start, file_len)?;
    let Some(ts) = TransferSyntaxRegistry.get(&ts_uid) else {
        return Ok(None); // dicom-object refuses unknown syntaxes before the data set
    };
    if !ts.can_decode_dataset() {
        return Ok(None);
    }
    f.seek(SeekFrom::Start(data_start)).map_err(|e| e.to_string())?;
    if DEFLATED.contains(&ts_uid.as_str()) {
        // The data set is one deflate stream: inflate it (bounded) and check
        // the lengths against what it inflates to, as dicom-object will see it.
        let mut inflated = Vec::new();
        flate2::read::DeflateDecoder::new(BufReader::new(f))
            .take(MAX_INFLATED + 1)
            .read_to_end(&mut inflated)
            .map_err(|e| format!("corrupt deflated data set: {e}"))?;
        if inflated.len() as u64 > MAX_INFLATED {
            return Err(format!("the deflated data set inflates to more than {MAX_INFLATED} bytes").into());
        }
        let explicit_le = TransferSyntaxRegistry
            .get("1.2.840.10008.1.2.1")
            .ok_or_else(|| "explicit VR little endian is not registered".to_string())?;
        let len = inflated.len() as u64;
        let mut end = End::default();
        walk_tokens(std::io::Cursor::new(inflated), explicit_le, len, &mut end)?;
        if end.padding_seen {
            // The walk stopped there and checked nothing after it, but the
            // inflated stream cannot be cut short for dicom-object as a file
            // can (fuzzing: an 800 MiB reserve after a group-0000 element).
            return Err(format!(
                "malformed deflated data set: the element after inflated byte {} is padding or group 0000",
                end.last
            )
            .into());
        }
        return Ok(None);
    }
    let mut end = End {
        last: data_start,
        padding_seen: false,
    };
    let walked = walk_tokens(BufReader::new(f), ts, file_len, &mut end);
    // Trailing padding (zeros or a (FFFC,FFFC) element) after the last
    // element: scanners and PACS exports write it, pydicom and GDCM read
    // such files; dicom-rs fails on it ("Could not read element header").
    let tolerable = match &walked {
        Ok(()) => end.padding_seen,
        Err(o) => !o.in_pixel_data,
    };
    if tolerable && end.last < file_len {
        if let Some(p) = padding_start(path, end.last, file_len) {
            return Ok(Some(p));
        }
    }
    if walked.is_ok() && end.padding_seen {
        // The walk stopped at an element that looked like padding but is not
        // followed by padding, so nothing after it was checked; dicom-object
        // would read on and trust those lengths (fuzzing: a 775 MB reserve).
        return Err(format!(
            "malformed data set: the element after byte {} is neither data nor trailing padding",
            end.last
        )
        .into());
    }
    walked.map(|()| None)
}

/// Where the walk got to: the end of the last value read, and whether it
/// stopped at an element that starts padding.
#[derive(Default)]
struct End {
    last: u64,
    padding_seen: bool,
}

/// Data Set Trailing Padding (FFFC,FFFC), PS3.10 §7.2: everything from it on
/// is padding. Group 0000 never occurs in a stored data set: dicom-rs reads
/// zero bytes as such elements before failing.
fn starts_padding(tag: dicom_core::Tag) -> bool {
    tag == dicom_core::Tag(0xFFFC, 0xFFFC) || tag.group() == 0x0000
}

/// Where trailing padding starts if the bytes of `path` from `last` (the end
/// of the last value) are only item/sequence delimiters (8 bytes each, which
/// close the data set) followed by either zero bytes to the end of the file
/// or a (FFFC,FFFC) element; `None` when anything else follows.
fn padding_start(path: &Path, last: u64, file_len: u64) -> Option<u64> {
    const DELIMITERS: [[u8; 4]; 4] = [
        [0xFE, 0xFF, 0x0D, 0xE0],
        [0xFE, 0xFF, 0xDD, 0xE0],
        [0xFF, 0xFE, 0xE0, 0x0D],
        [0xFF, 0xFE, 0xE0, 0xDD],
    ];
    const PADDING_TAG: [[u8; 4]; 2] = [[0xFC, 0xFF, 0xFC, 0xFF], [0xFF, 0xFC, 0xFF, 0xFC]];
    let mut f = BufReader::new(File::open(path).ok()?);
    f.seek(SeekFrom::Start(last)).ok()?;
    let mut p = last;
    let mut head = [0u8; 8];
    loop {
        let n = read_up_to(&mut f, &mut head).ok()?;
        if n == 8 && DELIMITERS.iter().any(|d| head[..4] == d[..]) && head[4..] == [0; 4] {
            p += 8;
            continue;
        }
        if n >= 4 && PADDING_TAG.iter().any(|t| head[..4] == t[..]) {
            return Some(p);
        }
        if head[..n].iter().any(|&b| b != 0) {
            return None;
        }
        break;
    }
    // The rest must be zeros, to the end of the file.
    let mut buf = vec![0u8; 64 << 10];
    loop {
        match f.read(&mut buf).ok()? {
            0 => return (p < file_len).then_some(p),
            n if buf[..n].iter().all(|&b| b == 0) => {}
            _ => return None,
        }
    }
}

/// Opens the DICOM file at `path` with `options`, reading only its first
/// `end` bytes when trailing padding follows the data set ([`check_lengths`]).
pub(crate) fn open(
    options: dicom_object::OpenFileOptions,
    path: &Path,
    end: Option<u64>,
) -> Result<dicom_object::DefaultDicomObject, String> {
    match end {
        None => options.open_file(path).map_err(|e| e.to_string()),
        Some(end) => {
            let file = File::open(path).map_err(|e| e.to_string())?;
            options.from_reader(file.take(end)).map_err(|e| e.to_string())
        }
    }
}

/// [`check_lengths`]'s end of the data set, for a second read of a file that
/// passed it.
pub(crate) fn data_end(path: &Path) -> Option<u64> {
    check_lengths(path).ok().flatten()
}

/// Largest inflated data set of a deflated file that is checked (and read).
const MAX_INFLATED: u64 = 1 << 30;

/// Walks every token from the source's current position; `file_len` is the
/// length of the whole source.
///
/// The walk runs dicom-parser's `DataSetReader` with dicom-object's default
/// options, the very reader `OpenFileOptions::open_file` builds its object
/// from, so it sees every length exactly as that read will: a lazy reader
/// that skips values parses some malformed files differently (fuzzing: a
/// 1.2 GB reserve that the lazy walk never saw). Each length is checked
/// after its header is decoded and before the reader reserves the value, so
/// the walk itself never allocates more than the bytes the file has left;
/// values are dropped as soon as they are read.
fn walk_tokens<R: Read>(source: R, ts: &dicom_encoding::TransferSyntax, file_len: u64, end: &mut End) -> Result<(), Overrun> {
    use dicom_parser::dataset::read::DataSetReaderOptions;
    use dicom_parser::dataset::{DataSetReader, DataToken};
    let start = end.last;
    let read = std::rc::Rc::new(std::cell::Cell::new(0u64));
    let counted = Counted {
        inner: source,
        read: read.clone(),
    };
    let reader = DataSetReader::new_with_ts_options(counted, ts, DataSetReaderOptions::default()).map_err(|e| e.to_string())?;
    let pos = || start + read.get();
    let too_long = |what: &str, len: u32, pixels: bool| -> Result<(), Overrun> {
        let at = pos();
        let left = file_len.saturating_sub(at);
        if len != u32::MAX && len as u64 > left {
            Err(Overrun {
                in_pixel_data: pixels,
                message: format!("{what} at byte {at} claims {len} bytes, but the file has only {left} bytes left"),
            })
        } else {
            Ok(())
        }
    };
    let malformed = |e: &dyn std::fmt::Display, pixels: bool| Overrun {
        in_pixel_data: pixels,
        message: format!("malformed data set: {e}"),
    };
    // Open sequences, innermost last: `true` for an encapsulated pixel
    // sequence. Only the data set's own pixel data (top level) may be cut
    // short by truncation: a PixelData element nested in a sequence item is
    // read whole by the header pass, whose `read_until` stops only at the
    // top level (fuzzing: a 4.2 GB reserve after a nested one).
    let mut open: Vec<bool> = Vec::new();
    // What the next token's value will be read for: top-level pixel data or not.
    let mut in_pixel_data = false;
    for token in reader {
        let token = token.map_err(|e| malformed(&e, in_pixel_data))?;
        let pixel_sequence = open.as_slice() == [true];
        match token {
            DataToken::ElementHeader(h) => {
                if starts_padding(h.tag) {
                    end.padding_seen = true;
                    break;
                }
                in_pixel_data = h.tag == tags::PIXEL_DATA && open.is_empty();
                misaligned(&h)?;
                too_long(&format!("value of {}", h.tag), h.len.0, in_pixel_data)?;
            }
            DataToken::SequenceStart { tag, len } => {
                if starts_padding(tag) {
                    end.padding_seen = true;
                    break;
                }
                too_long(&format!("sequence {tag}"), len.0, false)?;
                open.push(false);
            }
            DataToken::PixelSequenceStart => {
                open.push(true);
                in_pixel_data = open.as_slice() == [true];
            }
            DataToken::ItemStart { len } => too_long("item", len.0, pixel_sequence)?,
            DataToken::PrimitiveValue(_) | DataToken::ItemValue(_) | DataToken::OffsetTable(_) => {
                end.last = pos();
                in_pixel_data = pixel_sequence;
            }
            DataToken::SequenceEnd => {
                open.pop();
                in_pixel_data = false;
            }
            _ => {}
        }
    }
    Ok(())
}

/// Counts the bytes read through it: the position of a `DataSetReader`,
/// which does not expose its own.
struct Counted<R> {
    inner: R,
    read: std::rc::Rc<std::cell::Cell<u64>>,
}

impl<R: Read> Read for Counted<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.read.set(self.read.get() + n as u64);
        Ok(n)
    }
}

/// A binary value whose length is not a multiple of its VR's value size
/// (PS3.5 §6.2 requires it). dicom-parser reads `len / size` values, fewer
/// bytes than the length, and goes on parsing from inside the value, so the
/// lengths it then sees are not the ones walked here. Found by fuzzing: an FL
/// element of 10 bytes made dicom-object reserve 775 MB for the "element"
/// after it.
fn misaligned(header: &dicom_core::DataElementHeader) -> Result<(), Overrun> {
    use dicom_core::VR;
    let size = match header.vr {
        VR::US | VR::SS | VR::OW => 2,
        VR::AT | VR::UL | VR::SL | VR::FL | VR::OL | VR::OF => 4,
        VR::FD | VR::OD | VR::SV | VR::UV | VR::OV => 8,
        _ => 1,
    };
    let len = header.len.0;
    if len != u32::MAX && !len.is_multiple_of(size) {
        return Err(format!(
            "element {} ({}) has {len} bytes, not a multiple of {size}: malformed data set",
            header.tag, header.vr
        )
        .into());
    }
    Ok(())
}

/// Walks the file meta group from `start` exactly as dicom-object reads it
/// (`FileMetaTable::read_from`): the (0002,0000) group length first, then
/// element headers, decoded by dicom-encoding's own explicit VR little endian
/// decoder, until that many bytes are read, whatever their group. Returns the
/// transfer syntax UID and where the data set begins.
///
/// Found by fuzzing: an earlier hand-written walk stopped at the first
/// element outside group 0002 and read an unknown VR's length as 2 bytes,
/// where dicom-object reads on to the group length and takes an unknown VR
/// as UN (4-byte length): a 1 KB file then made dicom-object reserve 775 MB
/// for a UID. A header that dicom-object cannot decode ends the walk: it
/// fails there too, before reading any value.
fn walk_meta(f: &mut File, start: u64, file_len: u64) -> Result<(String, u64), String> {
    use dicom_core::Tag;
    use dicom_encoding::decode::{file_header_decoder, Decode};
    f.seek(SeekFrom::Start(start)).map_err(|e| e.to_string())?;
    let mut r = BufReader::new(f);
    let decoder = file_header_decoder();
    let mut pos = start;
    let mut ts = String::new();
    let mut group_length: Option<u64> = None;
    let mut read = 0u64;
    while group_length.is_none_or(|g| read < g) {
        let Ok((header, header_len)) = decoder.decode_header(&mut r) else {
            break;
        };
        let Some(len) = header.len.get().map(u64::from) else { break };
        pos += header_len as u64;
        if pos + len > file_len {
            return Err(format!(
                "meta element {} claims {len} bytes, but the file has only {} bytes left",
                header.tag,
                file_len.saturating_sub(pos)
            ));
        }
        match group_length {
            None if header.tag == Tag(0x0002, 0x0000) && len == 4 => {
                let mut v = [0u8; 4];
                r.read_exact(&mut v).map_err(|e| e.to_string())?;
                group_length = Some(u32::from_le_bytes(v) as u64);
            }
            None => break,
            Some(_) => {
                if header.tag == Tag(0x0002, 0x0010) {
                    // At most the rest of the file (checked above), as dicom-object reads it.
                    let mut v = vec![0u8; len as usize];
                    r.read_exact(&mut v).map_err(|e| e.to_string())?;
                    ts = String::from_utf8_lossy(&v)
                        .trim_matches(|c: char| c == '\0' || c == ' ')
                        .to_string();
                } else {
                    r.seek_relative(len as i64).map_err(|e| e.to_string())?;
                }
                read += header_len as u64 + len;
            }
        }
        pos += len;
    }
    Ok((ts, pos))
}

fn read_up_to(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}
