//! brickcast-server: the interactive viewer, `brickcast view`.
//!
//! HTTP + WebSocket over brickcast-core; no rendering logic of its own.
//! The page and its script are embedded in the binary ([`assets`]), so a
//! user with only cargo needs no Node. Routes:
//!
//! | route | what |
//! |---|---|
//! | `GET /`, `/app.js`, `/style.css` | the viewer page (built from `web/`) |
//! | `GET /api/info` | dims, spacing, world bounds, value range, modality, 256-bin histogram, limits; the labels (value, name, colour, opacity, visibility, voxels, mL) when there is a label map |
//! | `GET /api/presets` | every transfer-function preset's control points for this volume |
//! | `POST /api/tf/import`, `/api/tf/names`, `/api/tf/export` | transfer-function files in brickcast's and Slicer's formats, read and written by core ([`tf_files`]) |
//! | `GET /ws` | one tab's WebSocket: JSON updates in, JPEG frames and PNG stills out ([`protocol`]) |
//!
//! Nothing else is served: no file on disk other than the loaded volume
//! (already in memory) is reachable. The server binds to loopback unless
//! told otherwise; who may ask is checked by [`access`] (host names,
//! origins, the token off loopback), how long and how many by [`net`].
//!
//! Tabs share one [`Renderer`]: frames run on tokio's blocking pool, one at
//! a time, so the I/O threads keep serving. Stills are rendered in strips
//! and tabs' frames go before the next strip ([`lanes`]), so a 4096² still
//! does not stall the other tabs. Each tab coalesces its updates and
//! refines progressively ([`session`]).
//!
//! With a label map ([`Viewer::with_labels`]), composite frames, stills and
//! picks go through core's label render, on one [`LabelScene`] built when
//! the viewer starts; each tab has its own label table, mode and solo
//! label ([`protocol::TabLabels`]). That render is exact but slow, so its
//! frames are paced as their own cost class ([`pacing::CostClass`]): a
//! drag gets cut frames and a change a quick preview before the full
//! frame, as with any slow frame.

pub mod access;
pub mod assets;
pub mod encode;
pub mod info;
pub mod lanes;
pub mod net;
pub mod pacing;
pub mod protocol;
pub mod session;
pub mod tf_files;

pub use access::{Access, Token, TokenError};
pub use net::Limits;

use std::future::Future;
use std::net::{IpAddr, SocketAddr};
use std::sync::Arc;

use axum::extract::ws::WebSocketUpgrade;
use axum::extract::{Request, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use brickcast_core::labels::{LabelError, LabelMap, LabelMode, LabelScene, LabelTable};
use brickcast_core::scheduler::ParallelError;
use brickcast_core::transfer::presets;
use brickcast_core::{Parallelism, Renderer, RendererError, RendererOptions, TransferFunction, Volume};
use tokio::sync::Semaphore;

use crate::access::{Guard, Verdict};
use crate::encode::Buffers;
use crate::protocol::TabLabels;

/// Where the volume came from, for the info panel.
#[derive(Clone, Debug, Default)]
pub struct Source {
    /// File name, or "phantom".
    pub name: String,
    /// "CT", "MR", … when known (picks the default preset).
    pub modality: Option<String>,
    pub description: Option<String>,
    /// Warnings of the load (e.g. DICOM files skipped), shown in /api/info.
    pub warnings: Vec<String>,
}

/// A label map drawn with the volume (`brickcast view --labels`).
#[derive(Clone, Debug)]
pub struct Labels {
    pub map: LabelMap,
    /// Names, colours, opacities and visibility every tab starts from
    /// (each tab edits its own copy).
    pub table: LabelTable,
    /// The mode every tab starts in.
    pub mode: LabelMode,
    /// File name, for the panel.
    pub name: String,
    /// "seg.nrrd", or the format of the volume read as labels.
    pub format: String,
}

/// How the viewer renders and streams.
#[derive(Clone, Copy, Debug)]
pub struct ViewerConfig {
    /// Default JPEG quality of streamed frames, 1..=100 (a tab may change it).
    pub jpeg_quality: u8,
    /// Frame rate that interactive frames are cut to hold.
    pub target_fps: f64,
    pub parallelism: Parallelism,
    pub limits: Limits,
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
            limits: Limits::default(),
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
    /// Whether every request must carry a token (see [`access`]).
    pub access: Access,
}

impl Default for ServeOptions {
    fn default() -> Self {
        ServeOptions {
            host: IpAddr::from([127, 0, 0, 1]),
            port: DEFAULT_PORT,
            open_browser: true,
            config: ViewerConfig::default(),
            access: Access::Open,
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
    #[error("viewer limits are invalid: {0}")]
    BadLimits(&'static str),
    #[error(transparent)]
    Parallelism(#[from] ParallelError),
    #[error(transparent)]
    Renderer(#[from] RendererError),
    #[error("--labels: {0}")]
    Labels(#[from] LabelError),
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// What every tab shares.
pub(crate) struct Shared {
    pub(crate) renderer: Renderer,
    pub(crate) default_tf: Arc<TransferFunction>,
    pub(crate) config: ViewerConfig,
    pub(crate) buffers: Buffers,
    /// Whose turn it is at the renderer.
    pub(crate) lanes: lanes::Lanes,
    /// One permit per open tab ([`Limits::max_tabs`]).
    pub(crate) tabs: Arc<Semaphore>,
    /// The label map, when the viewer has one.
    pub(crate) labels: Option<LabelView>,
    info_json: String,
    presets_json: String,
}

/// A viewer's label map: the scene that label frames and picks march
/// (built once: its macro cells), and the labels tabs start with.
pub(crate) struct LabelView {
    pub(crate) scene: LabelScene<Volume, LabelMap>,
    pub(crate) start: TabLabels,
}

/// A viewer for one volume, ready to serve (clones share the renderer).
#[derive(Clone)]
pub struct Viewer {
    shared: Arc<Shared>,
    access: Access,
}

impl Viewer {
    /// Builds the renderer (bricked, block-wise) and the page's metadata,
    /// copying the volume's samples (the caller keeps the volume).
    pub fn new(volume: &Volume, source: Source, config: ViewerConfig) -> Result<Viewer, Error> {
        let page = Page::of(volume, &source, config, None)?;
        let renderer = Renderer::with_options(volume, config.renderer_options())?;
        Ok(page.with(renderer, config, None))
    }

    /// A viewer that draws `labels` with the volume: composite frames go
    /// through core's label render ([`LabelScene`], which keeps the volume;
    /// the bricked renderer gets a copy for the other blend modes, so the
    /// volume is held twice).
    pub fn with_labels(volume: Volume, labels: Labels, source: Source, config: ViewerConfig) -> Result<Viewer, Error> {
        let page = Page::of(&volume, &source, config, Some(&labels))?;
        let renderer = Renderer::with_options(&volume, config.renderer_options())?;
        // On the viewer's threads, as the renderer (frames take turns: one renders at a time).
        let scene = LabelScene::new(volume, labels.map)?.with_parallelism(config.parallelism)?;
        let view = LabelView {
            scene,
            start: TabLabels::new(labels.table, labels.mode),
        };
        Ok(page.with(renderer, config, Some(view)))
    }

    /// Like [`Self::new`], but moves the volume's samples into the renderer's
    /// bricks (peak memory one volume plus one slab of bricks, not two volumes).
    pub fn from_volume(volume: Volume, source: Source, config: ViewerConfig) -> Result<Viewer, Error> {
        let page = Page::of(&volume, &source, config, None)?;
        let renderer = Renderer::from_volume(volume, config.renderer_options())?;
        Ok(page.with(renderer, config, None))
    }

    /// Requires a token on every request (or not).
    pub fn with_access(mut self, access: Access) -> Viewer {
        self.access = access;
        self
    }

    /// Bytes of encoding buffers kept for the next frames.
    pub fn kept_buffer_bytes(&self) -> usize {
        self.shared.buffers.kept_bytes()
    }

    /// The routes, for a server listening on `local`.
    pub fn router(&self, local: SocketAddr) -> Router {
        let guard = Arc::new(Guard::new(local, self.access.clone()));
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
            .merge(tf_files::routes())
            .route("/ws", get(websocket))
            .fallback(|| async { (StatusCode::NOT_FOUND, "not found\n") })
            .layer(middleware::from_fn_with_state(guard, check_request))
            .with_state(self.shared.clone())
    }

    /// Serves on `listener` until `shutdown` completes.
    pub async fn run(self, listener: tokio::net::TcpListener, shutdown: impl Future<Output = ()>) -> Result<(), Error> {
        let app = self.router(listener.local_addr()?);
        net::serve(listener, app, self.shared.config.limits, shutdown).await;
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
    fn of(volume: &Volume, source: &Source, config: ViewerConfig, labels: Option<&Labels>) -> Result<Page, Error> {
        if !(1..=100).contains(&config.jpeg_quality) {
            return Err(Error::BadJpegQuality(config.jpeg_quality));
        }
        config.limits.check().map_err(Error::BadLimits)?;
        let mut info = info::Info::new(volume, source, config.jpeg_quality, config.target_fps, config.parallelism.workers());
        info.labels = labels.map(info::LabelsInfo::of);
        Ok(Page {
            default_tf: presets::preset(info.default_preset, volume.value_range()).expect("built-in presets are valid"),
            info_json: serde_json::to_string(&info).expect("plain fields serialize"),
            presets_json: serde_json::to_string(&info::presets(volume)).expect("plain fields serialize"),
        })
    }

    fn with(self, renderer: Renderer, config: ViewerConfig, labels: Option<LabelView>) -> Viewer {
        Viewer {
            shared: Arc::new(Shared {
                renderer,
                default_tf: Arc::new(self.default_tf),
                config,
                buffers: Buffers::default(),
                lanes: lanes::Lanes::default(),
                tabs: Arc::new(Semaphore::new(config.limits.max_tabs)),
                labels,
                info_json: self.info_json,
                presets_json: self.presets_json,
            }),
            access: Access::Open,
        }
    }
}

/// Builds the viewer for `volume` (and `labels`, if any), listens, prints
/// the URL, opens a browser (unless told not to) and serves until Ctrl-C.
pub fn serve(volume: Volume, labels: Option<Labels>, source: Source, opts: &ServeOptions) -> Result<(), Error> {
    let viewer = match labels {
        Some(l) => Viewer::with_labels(volume, l, source, opts.config)?,
        // The renderer takes the samples: no second copy of the volume.
        None => Viewer::from_volume(volume, source, opts.config)?,
    }
    .with_access(opts.access.clone());
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    let result = runtime.block_on(async {
        let addr = SocketAddr::new(opts.host, opts.port);
        let listener = tokio::net::TcpListener::bind(addr)
            .await
            .map_err(|source| Error::Bind { addr, source })?;
        let local = listener.local_addr()?;
        let url = match &opts.access {
            // The one place the token is printed.
            Access::Token(t) => format!("http://{local}/?token={}", t.reveal()),
            Access::Open => format!("http://{local}/"),
        };
        println!("brickcast view: {url}  (Ctrl-C stops)");
        warn_exposure(local, &opts.access);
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

/// Off loopback, says who can see the volume.
fn warn_exposure(local: SocketAddr, access: &Access) {
    if local.ip().is_loopback() {
        return;
    }
    let p = local.port();
    match access {
        Access::Token(_) => eprintln!(
            "note: listening on {local}, not on loopback: anyone who has the URL above (with its token) can view the volume. \
             An SSH tunnel to 127.0.0.1 keeps it private (ssh -L {p}:127.0.0.1:{p} host)."
        ),
        Access::Open => eprintln!(
            "WARNING: listening on {local} WITHOUT A TOKEN (--no-token): ANYONE WHO CAN REACH THIS ADDRESS CAN VIEW THE VOLUME. \
             Drop --no-token, or use the default 127.0.0.1 and an SSH tunnel (ssh -L {p}:127.0.0.1:{p} host)."
        ),
    }
}

/// Opens `url` in the default browser through the `open` crate (xdg-open,
/// gio, … on Linux and the BSDs; `open` on macOS; ShellExecute on Windows;
/// the Windows browser under WSL), in a thread, detached, so that a slow
/// or missing launcher never holds up the server. Failures are ignored:
/// the URL is printed.
fn open_browser(url: &str) {
    let url = url.to_string();
    std::thread::spawn(move || {
        let _ = open::that_detached(url);
    });
}

async fn websocket(ws: WebSocketUpgrade, State(shared): State<Arc<Shared>>) -> Response {
    // Messages over the protocol's limit but under the socket's get an error
    // reply and the connection stays; larger ones close it (code 1009).
    let place = shared.tabs.clone().try_acquire_owned();
    let max = shared.config.limits.max_tabs;
    ws.max_message_size(16 * protocol::MAX_MESSAGE_BYTES)
        .max_frame_size(16 * protocol::MAX_MESSAGE_BYTES)
        .on_upgrade(move |socket| async move {
            match place {
                Ok(place) => session::run(socket, shared, place).await,
                // A close frame with a reason, not a bare 503: the page's
                // WebSocket sees the reason, never the HTTP status.
                Err(_) => {
                    let why = format!("brickcast view has its limit of {max} tabs open; close one and reload");
                    session::refuse(socket, axum::extract::ws::close_code::AGAIN, why).await
                }
            }
        })
}

async fn check_request(State(guard): State<Arc<Guard>>, req: Request, next: Next) -> Response {
    let mut res = match guard.check(req.uri(), req.headers()) {
        Verdict::Refuse(status, why) => (status, format!("{why}\n")).into_response(),
        Verdict::Pass => next.run(req).await,
        Verdict::PassSetCookie => {
            let (method, uri) = (req.method().clone(), req.uri().clone());
            let res = next.run(req).await;
            guard.with_cookie(&method, &uri, || res)
        }
    };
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
            warnings: vec![],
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
        let no_tabs = Limits {
            max_tabs: 0,
            ..config.limits
        };
        assert!(matches!(
            Viewer::new(
                &brickcast_core::phantom::phantom([8, 8, 8]).unwrap(),
                source(),
                ViewerConfig { limits: no_tabs, ..config }
            ),
            Err(Error::BadLimits(_))
        ));
    }
}
