//! Transfer-function files for the page's "Save" and "Load": the formats
//! are core's ([`slicer`]), so the page parses none of them itself.
//!
//! | route | body | answer |
//! |---|---|---|
//! | `POST /api/tf/import?name=F&pick=P` | the file's text | the function as [`TransferJson`] |
//! | `POST /api/tf/names` | an MRML document's text | the names of its volume properties |
//! | `POST /api/tf/export?format=vp.json&name=N` | a [`TransferJson`] | Slicer's `.vp.json` text (`format=json`: brickcast's) |
//!
//! `name` is the file's name (its extension tells a `.vp` file), `pick`
//! the volume property of an MRML file with several. Bodies are capped at
//! [`MAX_TF_FILE_BYTES`] (413 above it) and must arrive within
//! [`BODY_TIMEOUT`] (408 after it: a trickled body does not hold a
//! connection for good); a file core refuses is a 400 with
//! core's one-line reason, naming the file. The routes sit
//! behind the same [`crate::access`] checks as every other route.

use std::time::Duration;

use axum::extract::{DefaultBodyLimit, FromRequest, Query, Request};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::post;
use axum::Router;
use brickcast_core::transfer::slicer;
use serde::Deserialize;

use crate::protocol::{build_tf, TransferJson};

/// Largest file accepted: brickcast-io's `MAX_TF_BYTES` (4 MiB), the cap
/// `brickcast render --tf` applies to the same files.
pub const MAX_TF_FILE_BYTES: usize = 4 << 20;

/// Time a request's body may take to arrive (4 MiB at 1 Mbit/s is 34 s).
pub const BODY_TIMEOUT: Duration = Duration::from_secs(60);

/// Longest `name` or `pick` accepted, bytes.
const MAX_NAME_BYTES: usize = 256;

#[derive(Debug, Default, Deserialize)]
struct ImportQuery {
    name: Option<String>,
    pick: Option<String>,
}

#[derive(Debug, Default, Deserialize)]
struct ExportQuery {
    format: Option<String>,
    name: Option<String>,
}

/// The three routes, with their body cap; the caller adds the access layer.
pub fn routes<S: Clone + Send + Sync + 'static>() -> Router<S> {
    Router::new()
        .route("/api/tf/import", post(import))
        .route("/api/tf/names", post(names))
        .route("/api/tf/export", post(export))
        .layer(DefaultBodyLimit::max(MAX_TF_FILE_BYTES))
}

fn refuse(message: String) -> Response {
    (StatusCode::BAD_REQUEST, format!("{message}\n")).into_response()
}

fn json(body: String) -> Response {
    ([(header::CONTENT_TYPE, "application/json")], body).into_response()
}

/// `text` is `None` above [`MAX_NAME_BYTES`]; a missing name is `default`.
fn short<'a>(what: &str, text: &'a Option<String>, default: &'a str) -> Result<&'a str, Response> {
    match text.as_deref() {
        Some(t) if t.len() > MAX_NAME_BYTES => Err(refuse(format!("{what} is over {MAX_NAME_BYTES} bytes"))),
        Some(t) => Ok(t),
        None => Ok(default),
    }
}

/// The body as text, within the cap and the time limit.
async fn read_body(req: Request) -> Result<String, Response> {
    match tokio::time::timeout(BODY_TIMEOUT, String::from_request(req, &())).await {
        Err(_) => Err((StatusCode::REQUEST_TIMEOUT, "the request body did not arrive in time\n").into_response()),
        Ok(Err(rejection)) => Err(rejection.into_response()),
        Ok(Ok(text)) => Ok(text),
    }
}

/// Runs core's parsing off the I/O threads (a 4 MiB XML file takes a while).
async fn blocking<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> Result<T, Response> {
    tokio::task::spawn_blocking(f)
        .await
        .map_err(|_| (StatusCode::INTERNAL_SERVER_ERROR, "the parser failed\n").into_response())
}

async fn import(Query(q): Query<ImportQuery>, req: Request) -> Response {
    let body = match read_body(req).await {
        Ok(b) => b,
        Err(r) => return r,
    };
    let name = match short("name", &q.name, "transfer function") {
        Ok(n) => n.to_string(),
        Err(r) => return r,
    };
    if let Err(r) = short("pick", &q.pick, "") {
        return r;
    }
    let pick = q.pick.filter(|p| !p.is_empty());
    let file = name.clone();
    let parsed = blocking(move || slicer::parse_any(&body, &file, pick.as_deref())).await;
    match parsed {
        Err(r) => r,
        // Core names the file in some messages (a .vp file's) already.
        Ok(Err(e)) if e.to_string().contains(name.as_str()) => refuse(e.to_string()),
        Ok(Err(e)) => refuse(format!("{name}: {e}")),
        Ok(Ok(tf)) => json(serde_json::to_string(&TransferJson::of(&tf)).expect("plain fields serialize")),
    }
}

async fn names(req: Request) -> Response {
    let body = match read_body(req).await {
        Ok(b) => b,
        Err(r) => return r,
    };
    match blocking(move || slicer::parse_mrml(&body)).await {
        Err(r) => r,
        Ok(Err(e)) => refuse(e.to_string()),
        Ok(Ok(all)) => {
            let names: Vec<&str> = all.iter().map(|p| p.name.as_str()).collect();
            json(serde_json::to_string(&names).expect("strings serialize"))
        }
    }
}

async fn export(Query(q): Query<ExportQuery>, req: Request) -> Response {
    let name = match short("name", &q.name, "brickcast") {
        Ok(n) => n.to_string(),
        Err(r) => return r,
    };
    let body = match read_body(req).await {
        Ok(b) => b,
        Err(r) => return r,
    };
    let tf_json: TransferJson = match serde_json::from_str(&body) {
        Ok(t) => t,
        Err(e) => return refuse(format!("transfer function: {e}")),
    };
    let tf = match build_tf(&tf_json) {
        Ok(tf) => tf,
        Err(e) => return refuse(e),
    };
    match q.format.as_deref().unwrap_or("vp.json") {
        "vp.json" => json(slicer::to_json(&tf, &name)),
        "json" => json(tf.to_json()),
        other => refuse(format!("format '{other}' is unknown (vp.json, json)")),
    }
}
