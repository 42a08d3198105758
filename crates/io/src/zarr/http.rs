//! A read-only Zarr store over HTTP(S): `GET` for a key, `GET` with a
//! `Range` header for byte ranges (a shard's index and inner chunks; a
//! server that ignores ranges and sends the whole object is sliced here),
//! `HEAD` for a size.
//!
//! Written here rather than taken from `zarrs_http`: that crate's reqwest
//! builds native-tls, so every build of brickcast would need OpenSSL
//! headers; ureq with rustls needs none (certificates: the Mozilla roots
//! of `webpki-roots`; an institution's own CA is not trusted yet).
//!
//! Bounds on what a server can make brickcast do:
//! - every body is read through a limit: [`MAX_METADATA_BYTES`] for
//!   metadata documents, [`MAX_OBJECT_BYTES`] for chunks and shards,
//!   whatever the server claims;
//! - connecting, the response headers and the body each time out
//!   ([`CONNECT_TIMEOUT`], [`RESPONSE_TIMEOUT`], [`BODY_TIMEOUT`]) rather
//!   than hang; there are no retries (a failed request fails the load,
//!   with the URL in the message).
//!
//! A 404 is a missing key (Zarr's rule: a missing chunk is the fill value).
//! So is a 403 on a metadata document: S3 and GCS answer 403 for a missing
//! key when listing is not allowed, and zarrs probes Zarr v3's `zarr.json`
//! before v2's `.zarray`. A 403 on a chunk stays an error: reading it as
//! the fill value would hide an access problem behind an empty volume.

use std::time::Duration;

use zarrs::storage::byte_range::{extract_byte_ranges, ByteRange, ByteRangeIterator};
use zarrs::storage::{Bytes, MaybeBytes, MaybeBytesIterator, ReadableStorageTraits, StorageError, StoreKey};

/// Largest chunk or shard read.
pub const MAX_OBJECT_BYTES: u64 = super::MAX_CHUNK_BYTES + (1 << 20);
/// Largest metadata document read (`zarr.json`, `.zarray`, `.zattrs`, …).
pub const MAX_METADATA_BYTES: u64 = 16 << 20;
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(15);
/// From the request sent to the response's headers.
pub const RESPONSE_TIMEOUT: Duration = Duration::from_secs(60);
/// For a whole body (a 1 GiB shard at 2 MB/s).
pub const BODY_TIMEOUT: Duration = Duration::from_secs(600);

/// A store at a base URL (`http://host/x.ome.zarr`).
pub struct HttpStore {
    base: String,
    agent: ureq::Agent,
}

fn is_metadata(key: &StoreKey) -> bool {
    let name = key.as_str().rsplit('/').next().unwrap_or("");
    matches!(name, "zarr.json" | ".zarray" | ".zattrs" | ".zgroup" | ".zmetadata")
}

impl HttpStore {
    pub fn new(base: &str) -> Self {
        let config = ureq::Agent::config_builder()
            .timeout_connect(Some(CONNECT_TIMEOUT))
            .timeout_recv_response(Some(RESPONSE_TIMEOUT))
            .timeout_recv_body(Some(BODY_TIMEOUT))
            // Statuses are read here: 404 is a missing key, not an error.
            .http_status_as_error(false)
            .build();
        HttpStore {
            base: base.trim_end_matches('/').to_string(),
            agent: config.into(),
        }
    }

    fn url(&self, key: &StoreKey) -> String {
        format!("{}/{}", self.base, key.as_str())
    }

    /// The object at `key`, or the bytes of `range` in it; `Ok(None)` when
    /// missing. The flag says whether the server sent just the range (206).
    fn fetch(&self, key: &StoreKey, range: Option<&ByteRange>) -> Result<Option<(Vec<u8>, bool)>, StorageError> {
        let url = self.url(key);
        let fail = |e: String| StorageError::Other(format!("GET {url}: {e}"));
        let mut request = self.agent.get(&url);
        if let Some(r) = range {
            let value = match *r {
                ByteRange::FromStart(start, None) => format!("bytes={start}-"),
                ByteRange::FromStart(start, Some(len)) if len > 0 => {
                    // The ranges come from a shard index, which the store wrote: checked.
                    let last = start
                        .checked_add(len - 1)
                        .ok_or_else(|| fail(format!("byte range {start}+{len} overflows")))?;
                    format!("bytes={start}-{last}")
                }
                ByteRange::FromStart(..) => return Ok(Some((Vec::new(), true))),
                ByteRange::Suffix(len) => format!("bytes=-{len}"),
            };
            request = request.header("Range", value);
        }
        let mut response = request.call().map_err(|e| fail(e.to_string()))?;
        let partial = match response.status().as_u16() {
            200 => false,
            206 => true,
            404 => return Ok(None),
            403 if is_metadata(key) => return Ok(None),
            s => return Err(fail(format!("HTTP status {s}"))),
        };
        let limit = if is_metadata(key) { MAX_METADATA_BYTES } else { MAX_OBJECT_BYTES };
        let body = response
            .body_mut()
            .with_config()
            .limit(limit)
            .read_to_vec()
            .map_err(|e| fail(e.to_string()))?;
        Ok(Some((body, partial)))
    }
}

impl ReadableStorageTraits for HttpStore {
    fn get(&self, key: &StoreKey) -> Result<MaybeBytes, StorageError> {
        Ok(self.fetch(key, None)?.map(|(b, _)| Bytes::from(b)))
    }

    fn get_partial_many<'a>(&'a self, key: &StoreKey, byte_ranges: ByteRangeIterator<'a>) -> Result<MaybeBytesIterator<'a>, StorageError> {
        let ranges: Vec<ByteRange> = byte_ranges.collect();
        let mut parts = Vec::with_capacity(ranges.len().min(1 << 16));
        // Fetched whole once if the server ignores ranges.
        let mut whole: Option<Vec<u8>> = None;
        for r in &ranges {
            if let Some(w) = &whole {
                parts.push(slice(self, key, w, r)?);
                continue;
            }
            let Some((bytes, partial)) = self.fetch(key, Some(r))? else {
                return Ok(None);
            };
            if partial {
                parts.push(Bytes::from(bytes));
            } else {
                parts.push(slice(self, key, &bytes, r)?);
                whole = Some(bytes);
            }
        }
        Ok(Some(Box::new(parts.into_iter().map(Ok))))
    }

    fn size_key(&self, key: &StoreKey) -> Result<Option<u64>, StorageError> {
        let url = self.url(key);
        let fail = |e: String| StorageError::Other(format!("HEAD {url}: {e}"));
        let response = self.agent.head(&url).call().map_err(|e| fail(e.to_string()))?;
        match response.status().as_u16() {
            200 => {}
            404 => return Ok(None),
            403 if is_metadata(key) => return Ok(None),
            s => return Err(fail(format!("HTTP status {s}"))),
        }
        let len = response.headers().get("content-length").and_then(|v| v.to_str().ok()?.parse().ok());
        len.map(Some).ok_or_else(|| fail("no Content-Length".into()))
    }

    fn supports_get_partial(&self) -> bool {
        true
    }
}

/// `range` of a whole object.
fn slice(store: &HttpStore, key: &StoreKey, whole: &[u8], range: &ByteRange) -> Result<Bytes, StorageError> {
    let mut out =
        extract_byte_ranges(whole, std::iter::once(*range)).map_err(|e| StorageError::Other(format!("{}: {e}", store.url(key))))?;
    Ok(Bytes::from(out.pop().unwrap_or_default()))
}
