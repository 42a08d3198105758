//! brickcast-server: the interactive viewer, `brickcast view`.
//!
//! HTTP + WebSocket over brickcast-core; no rendering logic of its own.
//! The page and its script are embedded in the binary ([`assets`]), so a
//! user with only cargo needs no Node. Routes:
//!
//! | route | what |
//! |---|---|
//! | `GET /`, `/app.js`, `/style.css` | the viewer page (built from `web/`) |
//! | `GET /api/info` | dims, spacing, world bounds, value range, modality, 256-bin histogram, limits |
//! | `GET /api/presets` | every transfer-function preset's control points for this volume |
//! | `GET /ws` | one tab's WebSocket: JSON updates in, JPEG frames and PNG stills out ([`protocol`]) |
//!
//! Nothing else is served: no file on disk other than the loaded volume
//! (already in memory) is reachable. The server binds to loopback unless
//! told otherwise; on loopback it also refuses requests whose `Host` is not
//! a loopback name (against DNS rebinding), and everywhere it refuses
//! cross-origin WebSocket and API requests (another site open in the same
//! browser must not read the volume).
//!
//! Tabs share one [`Renderer`]: frames run on tokio's blocking pool, one at
//! a time (the renderer serializes them), so the I/O threads keep serving.
//! Each tab coalesces its updates and refines progressively ([`session`]).

pub mod assets;
pub mod encode;
pub mod info;
pub mod pacing;
pub mod protocol;
pub mod session;

use std::future::Future;
use std::net::{IpAddr, SocketAddr};
use std::sync::Arc;

use axum::extract::ws::WebSocketUpgrade;
use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use brickcast_core::scheduler::ParallelError;
use brickcast_core::transfer::presets;
use brickcast_core::{Parallelism, Renderer, RendererError, RendererOptions, TransferFunction, Volume};

/// Where the volume came from, for the info panel.
#[derive(Clone, Debug, Default)]
pub struct Source {
    /// File name, or "phantom".
    pub name: String,
    /// "CT", "MR", … when known (picks the default preset).
    pub modality: Option<String>,
    pub description: Option<String>,
}

/// How the viewer renders and streams.
#[derive(Clone, Copy, Debug)]
pub struct ViewerConfig {
    /// Default JPEG quality of streamed frames, 1..=100 (a tab may change it).
    pub jpeg_quality: u8,
    /// Frame rate that interactive frames are cut to hold.
    pub target_fps: f64,
    pub parallelism: Parallelism,
}

impl ViewerConfig {
    /// The renderer every tab shares: bricked, block-wise, the best kernel level.
    fn renderer_options(&self) -> RendererOptions {
        RendererOptions {
            parallelism: self.parallelism,
            ..Default::default()
        }
    }
}

impl Default for ViewerConfig {
    fn default() -> Self {
        ViewerConfig {
            jpeg_quality: 85,
            target_fps: 20.0,
            parallelism: Parallelism::detect(),
        }
    }
}

/// `brickcast view`'s options.
#[derive(Clone, Debug)]
pub struct ServeOptions {
    pub host: IpAddr,
    /// 0 picks a free port.
    pub port: u16,
    pub open_browser: bool,
    pub config: ViewerConfig,
}

impl Default for ServeOptions {
    fn default() -> Self {
        ServeOptions {
            host: IpAddr::from([127, 0, 0, 1]),
            port: DEFAULT_PORT,
            open_browser: true,
            config: ViewerConfig::default(),
        }
    }
}

/// The viewer's default port.
pub const DEFAULT_PORT: u16 = 8432;

/// Errors that stop the server.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("cannot listen on {addr}: {source}")]
    Bind { addr: SocketAddr, source: std::io::Error },
    #[error("jpeg quality {0} is invalid: it must be in 1..=100")]
    BadJpegQuality(u8),
    #[error(transparent)]
    Parallelism(#[from] ParallelError),
    #[error(transparent)]
    Renderer(#[from] RendererError),
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// What every tab shares.
pub(crate) struct Shared {
    pub(crate) renderer: Renderer,
    pub(crate) default_tf: Arc<TransferFunction>,
    pub(crate) config: ViewerConfig,
    info_json: String,
    presets_json: String,
}

/// A viewer for one volume, ready to serve.
pub struct Viewer {
    shared: Arc<Shared>,
}

impl Viewer {
    /// Builds the renderer (bricked, block-wise) and the page's metadata,
    /// copying the volume's samples (the caller keeps the volume).
    pub fn new(volume: &Volume, source: Source, config: ViewerConfig) -> Result<Viewer, Error> {
        let page = Page::of(volume, &source, config)?;
        let renderer = Renderer::with_options(volume, config.renderer_options())?;
        Ok(page.with(renderer, config))
    }

    /// Like [`Self::new`], but moves the volume's samples into the renderer's
    /// bricks (peak memory one volume plus one slab of bricks, not two volumes).
    pub fn from_volume(volume: Volume, source: Source, config: ViewerConfig) -> Result<Viewer, Error> {
        let page = Page::of(&volume, &source, config)?;
        let renderer = Renderer::from_volume(volume, config.renderer_options())?;
        Ok(page.with(renderer, config))
    }

    /// The routes, for a server listening on `local`.
    pub fn router(&self, local: SocketAddr) -> Router {
        let guard = Arc::new(Guard::for_address(local));
        Router::new()
            .route("/", get(|| async { html(assets::INDEX_HTML) }))
            .route("/app.js", get(|| async { asset("text/javascript; charset=utf-8", assets::APP_JS) }))
            .route("/style.css", get(|| async { asset("text/css; charset=utf-8", assets::STYLE_CSS) }))
            .route(
                "/api/info",
                get(|State(s): State<Arc<Shared>>| async move { json(s.info_json.clone()) }),
            )
            .route(
                "/api/presets",
                get(|State(s): State<Arc<Shared>>| async move { json(s.presets_json.clone()) }),
            )
            .route("/ws", get(websocket))
            .fallback(|| async { (StatusCode::NOT_FOUND, "not found\n") })
            .layer(middleware::from_fn_with_state(guard, check_request))
            .with_state(self.shared.clone())
    }

    /// Serves on `listener` until `shutdown` completes.
    pub async fn run(self, listener: tokio::net::TcpListener, shutdown: impl Future<Output = ()>) -> Result<(), Error> {
        let app = self.router(listener.local_addr()?);
        tokio::select! {
            r = axum::serve(listener, app) => r?,
            _ = shutdown => {}
        }
        Ok(())
    }
}

/// What the page gets about the volume, computed before the renderer takes it.
struct Page {
    default_tf: TransferFunction,
    info_json: String,
    presets_json: String,
}

impl Page {
    fn of(volume: &Volume, source: &Source, config: ViewerConfig) -> Result<Page, Error> {
        if !(1..=100).contains(&config.jpeg_quality) {
            return Err(Error::BadJpegQuality(config.jpeg_quality));
        }
        let info = info::Info::new(volume, source, config.jpeg_quality, config.target_fps, config.parallelism.workers());
        Ok(Page {
            default_tf: presets::preset(info.default_preset, volume.value_range()).expect("built-in presets are valid"),
            info_json: serde_json::to_string(&info).expect("plain fields serialize"),
            presets_json: serde_json::to_string(&info::presets(volume)).expect("plain fields serialize"),
        })
    }

    fn with(self, renderer: Renderer, config: ViewerConfig) -> Viewer {
        Viewer {
            shared: Arc::new(Shared {
                renderer,
                default_tf: Arc::new(self.default_tf),
                config,
                info_json: self.info_json,
                presets_json: self.presets_json,
            }),
        }
    }
}

/// Builds the viewer for `volume`, listens, prints the URL,
/// opens a browser (unless told not to) and serves until Ctrl-C.
pub fn serve(volume: Volume, source: Source, opts: &ServeOptions) -> Result<(), Error> {
    // The renderer takes the samples: no second copy of the volume.
    let viewer = Viewer::from_volume(volume, source, opts.config)?;
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    let result = runtime.block_on(async {
        let addr = SocketAddr::new(opts.host, opts.port);
        let listener = tokio::net::TcpListener::bind(addr)
            .await
            .map_err(|source| Error::Bind { addr, source })?;
        let local = listener.local_addr()?;
        let url = format!("http://{local}/");
        println!("brickcast view: {url}  (Ctrl-C stops)");
        if !opts.host.is_loopback() {
            eprintln!(
                "warning: listening on {local}, not on loopback: anyone who can reach this address can view the volume. \
                 Prefer the default 127.0.0.1 and an SSH tunnel (ssh -L {p}:127.0.0.1:{p} host).",
                p = local.port()
            );
        }
        if opts.open_browser {
            open_browser(&url);
        }
        viewer
            .run(listener, async {
                let _ = tokio::signal::ctrl_c().await;
            })
            .await
    });
    // Frames in flight finish on the blocking pool; don't wait long for them.
    runtime.shutdown_timeout(std::time::Duration::from_secs(1));
    result
}

/// Starts `xdg-open URL` when it is on the PATH; failures are ignored (the URL is printed).
fn open_browser(url: &str) {
    let found = std::env::var_os("PATH")
        .map(|p| std::env::split_paths(&p).any(|d| d.join("xdg-open").is_file()))
        .unwrap_or(false);
    if !found {
        return;
    }
    let child = std::process::Command::new("xdg-open")
        .arg(url)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn();
    if let Ok(mut child) = child {
        // Reap it, so that no zombie stays behind.
        std::thread::spawn(move || child.wait());
    }
}

async fn websocket(ws: WebSocketUpgrade, State(shared): State<Arc<Shared>>) -> Response {
    // Messages over the protocol's limit but under the socket's get an error
    // reply and the connection stays; larger ones close it (code 1009).
    ws.max_message_size(16 * protocol::MAX_MESSAGE_BYTES)
        .max_frame_size(16 * protocol::MAX_MESSAGE_BYTES)
        .on_upgrade(move |socket| session::run(socket, shared))
}

/// Which `Host` and `Origin` headers are accepted.
struct Guard {
    /// Bound to loopback: only loopback host names (any port, so that an
    /// SSH tunnel may forward from another local port).
    loopback_only: bool,
}

impl Guard {
    fn for_address(local: SocketAddr) -> Guard {
        Guard {
            loopback_only: local.ip().is_loopback(),
        }
    }

    fn check(&self, headers: &HeaderMap) -> Result<(), &'static str> {
        let host = headers
            .get(header::HOST)
            .and_then(|h| h.to_str().ok())
            .ok_or("missing Host header")?;
        if self.loopback_only && !is_loopback_name(host) {
            return Err("this viewer only answers to loopback host names");
        }
        // Browsers send Origin on WebSocket and cross-origin requests: it
        // must be this server itself.
        if let Some(origin) = headers.get(header::ORIGIN) {
            let ok = origin
                .to_str()
                .ok()
                .and_then(|o| o.strip_prefix("http://"))
                .is_some_and(|o| o.eq_ignore_ascii_case(host));
            if !ok {
                return Err("cross-origin requests are refused");
            }
        }
        Ok(())
    }
}

/// `localhost`, `127.x.y.z` or `[::1]`, with or without a port.
fn is_loopback_name(host: &str) -> bool {
    let name = match host.rsplit_once(':') {
        // "[::1]:8432", "127.0.0.1:8432", "localhost:8432"; a bare "::1" has no brackets.
        Some((name, port)) if port.bytes().all(|b| b.is_ascii_digit()) && !name.ends_with(':') => name,
        _ => host,
    };
    let name = name.trim_start_matches('[').trim_end_matches(']');
    name.eq_ignore_ascii_case("localhost") || name.parse::<IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

async fn check_request(State(guard): State<Arc<Guard>>, req: Request, next: Next) -> Response {
    if let Err(why) = guard.check(req.headers()) {
        return (StatusCode::FORBIDDEN, format!("{why}\n")).into_response();
    }
    let mut res = next.run(req).await;
    let h = res.headers_mut();
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    h.insert(header::X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff"));
    h.insert(header::REFERRER_POLICY, HeaderValue::from_static("no-referrer"));
    h.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    res
}

fn html(body: &'static str) -> Response {
    let csp =
        "default-src 'self'; img-src 'self' blob: data:; connect-src 'self'; style-src 'self'; script-src 'self'; frame-ancestors 'none'";
    (
        [
            (header::CONTENT_TYPE, "text/html; charset=utf-8"),
            (header::CONTENT_SECURITY_POLICY, csp),
        ],
        body,
    )
        .into_response()
}

fn asset(mime: &'static str, body: &'static str) -> Response {
    ([(header::CONTENT_TYPE, mime)], body).into_response()
}

fn json(body: String) -> Response {
    ([(header::CONTENT_TYPE, "application/json")], body).into_response()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_moved_volume_serves_the_same_page_and_frames_as_a_copied_one() {
        let volume = brickcast_core::phantom::phantom([24, 20, 18]).unwrap();
        let source = || Source {
            name: "phantom".into(),
            modality: Some("CT".into()),
            description: None,
        };
        let config = ViewerConfig::default();
        let copied = Viewer::new(&volume, source(), config).unwrap();
        let moved = Viewer::from_volume(volume, source(), config).unwrap();
        let (a, b) = (&copied.shared, &moved.shared);
        assert_eq!(a.info_json, b.info_json);
        assert_eq!(a.presets_json, b.presets_json);
        let settings = brickcast_core::RenderSettings {
            width: 32,
            height: 24,
            ..Default::default()
        };
        let (fa, fb) = (
            a.renderer.render(&a.default_tf, &settings).unwrap(),
            b.renderer.render(&b.default_tf, &settings).unwrap(),
        );
        assert!(fa.to_rgba8([0.0; 3]) == fb.to_rgba8([0.0; 3]));
        assert!(matches!(
            Viewer::from_volume(
                brickcast_core::phantom::phantom([8, 8, 8]).unwrap(),
                source(),
                ViewerConfig { jpeg_quality: 0, ..config }
            ),
            Err(Error::BadJpegQuality(0))
        ));
    }

    fn headers(pairs: &[(&'static str, &'static str)]) -> HeaderMap {
        let mut h = HeaderMap::new();
        for (k, v) in pairs {
            h.insert(*k, HeaderValue::from_static(v));
        }
        h
    }

    #[test]
    fn loopback_guard_refuses_other_hosts_and_origins() {
        let g = Guard::for_address("127.0.0.1:8432".parse().unwrap());
        assert!(g.check(&headers(&[("host", "127.0.0.1:8432")])).is_ok());
        assert!(g
            .check(&headers(&[("host", "localhost:8432"), ("origin", "http://localhost:8432")]))
            .is_ok());
        // A tunnel from another local port.
        assert!(g.check(&headers(&[("host", "localhost:9000")])).is_ok());
        assert!(g.check(&headers(&[("host", "[::1]:8432")])).is_ok());
        assert!(g.check(&headers(&[("host", "127.0.0.1")])).is_ok());
        // DNS rebinding: a foreign name that resolves to us.
        assert!(g.check(&headers(&[("host", "evil.example:8432")])).is_err());
        assert!(g.check(&headers(&[("host", "localhost.evil.example:8432")])).is_err());
        assert!(g.check(&headers(&[("host", "10.0.0.1:8432")])).is_err());
        // Another site's page opening our WebSocket.
        assert!(g
            .check(&headers(&[("host", "127.0.0.1:8432"), ("origin", "http://evil.example")]))
            .is_err());
        assert!(g.check(&headers(&[])).is_err());
        // Bound elsewhere: any host, but still same-origin only.
        let g = Guard::for_address("0.0.0.0:8432".parse().unwrap());
        assert!(g.check(&headers(&[("host", "scanner.lan:8432")])).is_ok());
        assert!(g
            .check(&headers(&[("host", "scanner.lan:8432"), ("origin", "http://evil.example")]))
            .is_err());
    }
}
