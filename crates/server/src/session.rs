//! One browser tab: its state, its frame loop and coalescing.
//!
//! A tab has at most one frame in flight. Updates that arrive meanwhile are
//! merged into the tab's state (each replaces what it sets), so when the
//! frame is done the next one shows the latest state and a drag never
//! queues stale frames. What to render next, in order:
//! 1. a requested still (PNG, full quality, the size asked for);
//! 2. the state, if it changed: cut by the [`Pacer`] while `interactive`,
//!    full quality otherwise, except that a full frame predicted to take
//!    more than [`PREVIEW_ABOVE`] frame times (or of a blend mode not yet
//!    measured) is preceded by a cut preview, so that a mode switch or a
//!    huge canvas still answers at once;
//! 3. the full-quality frame: right after a preview, or [`REFINE_AFTER`]
//!    after the last cut frame of a drag when no input came (for clients
//!    that never send `interactive: false`).
//!
//! A frame in flight is not interrupted (the renderer has no cancellation);
//! the preview rule keeps the frames that follow input short, and stills
//! are rendered in strips that let other tabs' frames go first ([`lanes`]).
//! A full-quality frame drawn with labels (core's exact label march, which
//! may take seconds) goes in strips too, and is given up between two
//! strips when newer input has come: the next frame shows that input.
//! Rendering runs on tokio's blocking pool, where the frames of all tabs
//! take turns at the one renderer: a tab never waits on an I/O thread.
//!
//! Picks (which label is under the cursor) are answered beside the frames,
//! one at a time per tab, the latest request replacing one not yet
//! started; they take no turn at the renderer (a pick marches one ray).
//!
//! A tab is pinged every third of [`Limits::idle_timeout`] and dropped when
//! nothing (not even a pong) came for that long, or when a message takes
//! longer than that to send (the peer stopped reading).

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::extract::ws::{close_code, CloseFrame, Message, Utf8Bytes, WebSocket};
use brickcast_core::labels::{LabelError, LabelMap, LabelMode, LabelScene, LabelTable};
use brickcast_core::render::VolumeInfo;
use brickcast_core::{BlendMode, Image, RenderSettings, TransferFunction, Volume};
use tokio::sync::{mpsc, OwnedSemaphorePermit};

use crate::encode::{self, Buffers};
use crate::lanes;
#[cfg(doc)]
use crate::net::Limits;
use crate::pacing::{CostClass, Pacer, Plan};
use crate::protocol::{self, ClientMessage, FrameHeader, PickReply, PickRequest, PickedLabel, TabState};
use crate::Shared;

/// Quiet time after a cut frame before the full-quality one.
pub const REFINE_AFTER: Duration = Duration::from_millis(200);
/// A full frame predicted to take more than this many target frame times
/// gets a cut preview first.
pub const PREVIEW_ABOVE: f64 = 6.0;
/// Pixels of one strip of a full-quality label frame (given up between strips for newer input).
pub const LABEL_STRIP_PIXELS: usize = 64 * 1024;
/// Frames sent within this window give the `fps` of a frame's header.
const FPS_WINDOW: Duration = Duration::from_millis(1500);

/// What one render job was asked to do.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Frame(Plan),
    Still,
}

/// What a finished job was, and what came of it.
struct Done {
    kind: Kind,
    class: CostClass,
    /// A preview of a non-interactive state: the full frame follows at once.
    preview: bool,
    seq: u64,
    full: [usize; 2],
    /// `None`: given up for newer input before it was done (nothing to send).
    result: Option<Result<Encoded, String>>,
}

struct Encoded {
    bytes: Vec<u8>,
    width: usize,
    height: usize,
    sample_distance: f64,
    render_ms: f64,
    encode_ms: f64,
}

/// Runs one tab until its socket closes, it goes idle, or it stops reading.
/// `_place` is the tab's place under [`Limits::max_tabs`], freed on return.
pub(crate) async fn run(socket: WebSocket, shared: Arc<Shared>, _place: OwnedSemaphorePermit) {
    let limits = shared.config.limits;
    let mut link = Link {
        socket,
        timeout: limits.idle_timeout,
        heard: Instant::now(),
    };
    let mut tab = Tab::new(shared.default_tf.clone(), shared.config.jpeg_quality, shared.config.target_fps);
    tab.state = tab.state.with_labels(shared.labels.as_ref().map(|l| l.start.clone()));
    let (done_tx, mut done_rx) = mpsc::channel::<Done>(1);
    let (pick_tx, mut pick_rx) = mpsc::channel::<String>(1);
    let mut ping = tokio::time::interval(limits.idle_timeout / 3);
    ping.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let ended = loop {
        if !tab.busy {
            if let Some(job) = tab.next_job(shared.renderer.info()) {
                tab.busy = true;
                job.spawn(shared.clone(), done_tx.clone());
            }
        }
        if !tab.picking {
            if let Some(req) = tab.pick.take() {
                tab.picking = true;
                spawn_pick(shared.clone(), tab.state.clone(), req, pick_tx.clone());
            }
        }
        let refine = tab.refine_at.filter(|_| !tab.busy);
        let step = tokio::select! {
            msg = link.socket.recv() => link.receive(msg, &mut tab, &shared).await,
            Some(done) = done_rx.recv() => {
                tab.busy = false;
                match tab.finish(done, Instant::now(), &shared.buffers) {
                    Some(out) => link.send(out).await,
                    None => Ok(()),
                }
            }
            Some(reply) = pick_rx.recv() => {
                tab.picking = false;
                link.send(Message::Text(reply.into())).await
            }
            _ = sleep_until(refine), if refine.is_some() => {
                tab.refine_at = None;
                tab.full_next = true;
                Ok(())
            }
            _ = ping.tick() => link.ping().await,
        };
        if let Err(end) = step {
            break end;
        }
    };
    if let Some((code, reason)) = ended {
        link.close(code, reason).await;
    }
}

/// A tab's socket, with the time it was last heard from.
struct Link {
    socket: WebSocket,
    /// See [`Limits::idle_timeout`].
    timeout: Duration,
    heard: Instant,
}

/// Why a tab ends: the close frame to send, or none (the socket is gone).
type End = Option<(u16, &'static str)>;

impl Link {
    /// Sends within the timeout: a tab that stops reading must not hold a
    /// frame (and its place) forever.
    async fn send(&mut self, msg: Message) -> Result<(), End> {
        match tokio::time::timeout(self.timeout, self.socket.send(msg)).await {
            Ok(Ok(())) => Ok(()),
            Ok(Err(_)) | Err(_) => Err(None),
        }
    }

    /// Browsers answer pings by themselves; a peer that answers nothing for
    /// the idle timeout is gone (or hostile).
    async fn ping(&mut self) -> Result<(), End> {
        if self.heard.elapsed() >= self.timeout {
            return Err(Some((close_code::AWAY, "idle: no reply to pings")));
        }
        self.send(Message::Ping(Default::default())).await
    }

    async fn receive(&mut self, msg: Option<Result<Message, axum::Error>>, tab: &mut Tab, shared: &Shared) -> Result<(), End> {
        let msg = match msg {
            Some(Ok(msg)) => msg,
            // Over the socket's size limit, or not WebSocket at all.
            Some(Err(_)) => return Err(Some((close_code::SIZE, "message too large or malformed"))),
            None => return Err(None),
        };
        self.heard = Instant::now();
        match msg {
            Message::Text(text) => match tab.receive(text.as_str(), shared) {
                Err((seq, e)) => self.send(Message::Text(protocol::error_message(seq, &e).into())).await,
                Ok(()) => Ok(()),
            },
            Message::Binary(_) => {
                let e = protocol::error_message(None, "binary messages are not accepted; send JSON text");
                self.send(Message::Text(e.into())).await
            }
            Message::Close(_) => Err(Some((close_code::NORMAL, "bye"))),
            Message::Ping(_) | Message::Pong(_) => Ok(()),
        }
    }

    async fn close(&mut self, code: u16, reason: &'static str) {
        let _ = self.send(Message::Close(Some(close_frame(code, reason)))).await;
    }
}

/// Ends a WebSocket at once with `code` and `reason` (a tab over the cap).
pub(crate) async fn refuse(mut socket: WebSocket, code: u16, reason: String) {
    let frame = CloseFrame {
        code,
        reason: Utf8Bytes::from(reason),
    };
    let _ = tokio::time::timeout(Duration::from_secs(5), socket.send(Message::Close(Some(frame)))).await;
}

fn close_frame(code: u16, reason: &'static str) -> CloseFrame {
    CloseFrame {
        code,
        reason: Utf8Bytes::from_static(reason),
    }
}

async fn sleep_until(t: Option<Instant>) {
    if let Some(t) = t {
        tokio::time::sleep_until(t.into()).await;
    }
}

struct Tab {
    state: TabState,
    pacer: Pacer,
    /// The state changed since the last frame started.
    dirty: bool,
    /// Render the state at full quality next (after a preview or a drag).
    full_next: bool,
    /// A still was asked for: its seq and size.
    still: Option<(u64, [usize; 2])>,
    busy: bool,
    /// The latest pick asked for and not yet started (a newer one replaces it).
    pick: Option<PickRequest>,
    /// A pick is being answered (one at a time).
    picking: bool,
    /// Updates accepted so far: a full label frame in flight gives up when
    /// this moves on ([`Job::superseded`]).
    inputs: Arc<AtomicU64>,
    /// When to render the full-quality frame after a cut one.
    refine_at: Option<Instant>,
    frames: u64,
    /// When the frames of the last [`FPS_WINDOW`] were sent.
    sent: VecDeque<Instant>,
}

struct Job {
    kind: Kind,
    class: CostClass,
    preview: bool,
    tf: Arc<TransferFunction>,
    settings: RenderSettings,
    background: [f32; 3],
    jpeg_quality: u8,
    seq: u64,
    full: [usize; 2],
    /// The table and mode of a frame drawn with labels.
    labels: Option<(Arc<LabelTable>, LabelMode)>,
    /// The tab's count of accepted updates, and its value when this job was made.
    inputs: (Arc<AtomicU64>, u64),
    /// A full-quality frame of a state that is not interactive: given up for
    /// newer input (a drag's own frames never are, or none would arrive).
    may_give_up: bool,
}

impl Tab {
    /// A new tab's state: the default transfer function, nothing asked yet.
    fn new(tf: Arc<TransferFunction>, jpeg_quality: u8, target_fps: f64) -> Tab {
        Tab {
            state: TabState::new(tf, jpeg_quality),
            pacer: Pacer::new(target_fps),
            dirty: false,
            full_next: false,
            still: None,
            busy: false,
            pick: None,
            picking: false,
            inputs: Arc::new(AtomicU64::new(0)),
            refine_at: None,
            frames: 0,
            sent: VecDeque::new(),
        }
    }

    /// Applies one client message; on error, the seq (if known) and why.
    fn receive(&mut self, text: &str, shared: &Shared) -> Result<(), (Option<u64>, String)> {
        match protocol::parse(text).map_err(|e| (None, e))? {
            ClientMessage::Update(u) => {
                let seq = u.seq;
                self.state = self.state.apply(*u, shared.renderer.info()).map_err(|e| (Some(seq), e))?;
                self.inputs.fetch_add(1, Ordering::Relaxed);
                self.dirty = true;
                self.full_next = false;
                self.refine_at = None;
            }
            ClientMessage::Still(s) => {
                let size = s.size.unwrap_or(self.state.size);
                protocol::check_size(size).map_err(|e| (Some(s.seq), e))?;
                self.still = Some((s.seq, size));
            }
            ClientMessage::Pick(p) => {
                let [w, h] = self.state.size;
                if self.state.labels.is_none() {
                    return Err((Some(p.seq), NO_LABELS.into()));
                }
                if p.x >= w || p.y >= h {
                    return Err((
                        Some(p.seq),
                        format!("pick: pixel ({}, {}) is outside the tab's {w}x{h} frame", p.x, p.y),
                    ));
                }
                self.pick = Some(p);
            }
        }
        Ok(())
    }

    fn next_job(&mut self, info: &VolumeInfo) -> Option<Job> {
        let s = &self.state;
        // Composite frames are drawn with the labels, if there are any.
        let labelled = s.labels.as_ref().filter(|_| s.render.blend == BlendMode::Composite);
        let class = CostClass {
            blend: s.render.blend,
            shading: s.render.shading,
            labels: labelled.map(|l| l.mode),
        };
        let job = |kind: Kind, size: [usize; 2], seq: u64, preview: bool| {
            let mut settings = s.settings(size);
            if let Kind::Frame(plan) = kind {
                (settings.width, settings.height) = plan.size(size[0], size[1]);
                if plan.step > 1.0 {
                    let d = settings.sample_distance_mm(info) * plan.step;
                    settings.sample_distance = Some(d);
                    // A coarser step must stay valid (at most the volume's
                    // diagonal); if not, keep the tab's own.
                    if settings.validate(info).is_err() {
                        settings.sample_distance = s.render.sample_distance;
                    }
                }
            }
            Job {
                kind,
                class,
                preview,
                tf: s.tf.clone(),
                settings,
                background: s.render.background,
                jpeg_quality: s.jpeg_quality,
                seq,
                full: size,
                labels: labelled.map(|l| (l.drawn(), l.mode)),
                inputs: (self.inputs.clone(), self.inputs.load(Ordering::Relaxed)),
                may_give_up: kind == Kind::Frame(Plan::FULL) && !s.interactive,
            }
        };
        if let Some((seq, size)) = self.still.take() {
            return Some(job(Kind::Still, size, seq, false));
        }
        if !(self.dirty || self.full_next) {
            return None;
        }
        let [w, h] = s.size;
        let distance = s.settings(s.size).sample_distance_mm(info);
        let cut = self.pacer.plan(class, w, h, distance);
        let (plan, preview) = if self.full_next {
            (Plan::FULL, false)
        } else if s.interactive {
            (cut, false)
        } else {
            let limit = PREVIEW_ABOVE * self.pacer.target_ms();
            let slow = self.pacer.full_ms(class, w, h, distance).is_none_or(|ms| ms > limit);
            if slow && cut != Plan::FULL {
                (cut, true)
            } else {
                (Plan::FULL, false)
            }
        };
        self.dirty = false;
        self.full_next = false;
        Some(job(Kind::Frame(plan), s.size, s.seq, preview))
    }

    /// The message for a finished job (none for one given up); schedules
    /// refinement after a cut frame.
    fn finish(&mut self, done: Done, now: Instant, buffers: &Buffers) -> Option<Message> {
        let enc = match done.result? {
            Ok(e) => e,
            Err(e) => return Some(Message::Text(protocol::error_message(Some(done.seq), &e).into())),
        };
        let (kind, mime, plan) = match done.kind {
            Kind::Frame(plan) => ("frame", "image/jpeg", plan),
            Kind::Still => ("still", "image/png", Plan::FULL),
        };
        if let Kind::Frame(_) = done.kind {
            let ms = enc.render_ms + enc.encode_ms;
            self.pacer.observe(done.class, enc.width, enc.height, enc.sample_distance, ms);
            if plan != Plan::FULL && !self.dirty {
                if done.preview {
                    self.full_next = true;
                } else {
                    self.refine_at = Some(now + REFINE_AFTER);
                }
            }
        }
        self.frames += 1;
        self.sent.push_back(now);
        // The rate over the frames of the last FPS_WINDOW; 0 once input has
        // paused (a lone frame has no rate).
        while self.sent.front().is_some_and(|t| now.duration_since(*t) > FPS_WINDOW) {
            self.sent.pop_front();
        }
        let span = self.sent.front().map_or(0.0, |t| now.duration_since(*t).as_secs_f64());
        let fps = if self.sent.len() > 1 && span > 0.0 {
            (self.sent.len() - 1) as f64 / span
        } else {
            0.0
        };
        let header = FrameHeader {
            kind,
            seq: done.seq,
            frame: self.frames,
            width: enc.width,
            height: enc.height,
            full_width: done.full[0],
            full_height: done.full[1],
            interactive: plan != Plan::FULL,
            scale: plan.scale,
            step: plan.step,
            sample_distance: enc.sample_distance,
            render_ms: enc.render_ms,
            encode_ms: enc.encode_ms,
            fps,
            mime,
        };
        let packed = header.pack(&enc.bytes);
        buffers.give(enc.bytes);
        Some(Message::Binary(packed.into()))
    }
}

impl Job {
    /// Renders on tokio's blocking pool and reports to `tx`.
    fn spawn(self, shared: Arc<Shared>, tx: mpsc::Sender<Done>) {
        tokio::task::spawn_blocking(move || {
            // A tab that left while its frame waited for its turn (a client
            // gone mid-frame) wants nothing, and its frame must not hold up
            // the others (the soak starved a good tab that way).
            let gone = || tx.is_closed();
            let failed = Some(self.done(Some(Err("internal error: rendering this frame failed".into()))));
            // A panic must not leave the tab waiting for this frame forever.
            let done = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| self.run(&shared, &gone))).unwrap_or(failed);
            // The tab may be gone; then nobody wants the frame.
            if let Some(done) = done {
                let _ = tx.blocking_send(done);
            }
        });
    }

    fn done(&self, result: Option<Result<Encoded, String>>) -> Done {
        Done {
            kind: self.kind,
            class: self.class,
            preview: self.preview,
            seq: self.seq,
            full: self.full,
            result,
        }
    }

    /// Renders on its turn; `None` when `gone` says the tab left before its
    /// turn came (or, for a still, before its next strip).
    fn run(&self, shared: &Shared, gone: &dyn Fn() -> bool) -> Option<Done> {
        let info = shared.renderer.info();
        // From before the turn: a frame that waited for a strip (or another
        // tab's frame) was slow for the user, and the pacer hears so.
        let t0 = Instant::now();
        let labelled = shared.labels.as_ref().zip(self.labels.as_ref());
        let (tf, settings) = (&*self.tf, &self.settings);
        let result = match (self.kind, labelled) {
            (Kind::Frame(_), labelled) => {
                let _turn = shared.lanes.frame();
                if gone() {
                    return None;
                }
                match labelled {
                    Some((view, (table, mode))) => match self.label_frame(&view.scene, table, *mode) {
                        Ok(None) => return Some(self.done(None)),
                        Ok(Some(image)) => Ok(image),
                        Err(e) => Err(e.to_string()),
                    },
                    None => shared.renderer.render(tf, settings).map_err(|e| e.to_string()),
                }
            }
            (Kind::Still, Some((view, (table, mode)))) => {
                let rows = |rows| view.scene.render_rows(tf, settings, table, *mode, rows);
                lanes::still_with(&shared.lanes, info, settings, rows, gone)
                    .map_err(|e| e.to_string())
                    .transpose()?
            }
            (Kind::Still, None) => lanes::still(&shared.renderer, &shared.lanes, tf, settings, gone)
                .map_err(|e| e.to_string())
                .transpose()?,
        };
        let render_ms = t0.elapsed().as_secs_f64() * 1e3;
        let result = result.and_then(|image| {
            let t1 = Instant::now();
            let bytes = match self.kind {
                Kind::Frame(_) => encode::jpeg(&image, self.background, self.jpeg_quality, &shared.buffers)?,
                Kind::Still => encode::png(&image, self.background, &shared.buffers)?,
            };
            Ok(Encoded {
                bytes,
                width: image.width,
                height: image.height,
                sample_distance: self.settings.sample_distance_mm(info),
                render_ms,
                encode_ms: t1.elapsed().as_secs_f64() * 1e3,
            })
        });
        Some(self.done(Some(result)))
    }

    /// Newer input came since this job was made.
    fn superseded(&self) -> bool {
        self.inputs.0.load(Ordering::Relaxed) != self.inputs.1
    }

    /// A frame through core's label render. A full-quality one after input
    /// stopped (which may take seconds) goes in strips of
    /// [`LABEL_STRIP_PIXELS`] and is given up (`None`) between two strips
    /// when newer input has come, so that a drag right after a change is not
    /// held up by it; cut frames are short, and the frames of a drag must
    /// arrive, so they go whole.
    fn label_frame(&self, scene: &LabelScene<Volume, LabelMap>, table: &LabelTable, mode: LabelMode) -> Result<Option<Image>, LabelError> {
        let (tf, s) = (&*self.tf, &self.settings);
        if !self.may_give_up {
            return scene.render(tf, s, table, mode).map(Some);
        }
        let mut image = Image::try_new(s.width, s.height)?;
        let rows = (LABEL_STRIP_PIXELS / s.width.max(1)).max(1);
        for y in (0..s.height).step_by(rows) {
            if self.superseded() {
                return Ok(None);
            }
            let strip = y..(y + rows).min(s.height);
            let part = scene.render_rows(tf, s, table, mode, strip.clone())?;
            image.pixels[strip.start * s.width..strip.end * s.width].copy_from_slice(&part.pixels);
        }
        Ok(Some(image))
    }
}

/// Why a pick is refused on a volume without labels.
const NO_LABELS: &str = "pick: this volume has no label map (start brickcast view with --labels FILE)";

/// Answers `req` on the blocking pool (a pick marches one ray, but builds
/// the frame's tables first) and sends the reply text to `tx`.
fn spawn_pick(shared: Arc<Shared>, state: TabState, req: PickRequest, tx: mpsc::Sender<String>) {
    tokio::task::spawn_blocking(move || {
        let answer = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| pick(&shared, &state, &req)))
            .unwrap_or_else(|_| Err("internal error: this pick failed".into()));
        let text = match answer {
            Ok(reply) => serde_json::to_string(&reply).expect("plain fields serialize"),
            Err(e) => protocol::error_message(Some(req.seq), &e),
        };
        let _ = tx.blocking_send(text);
    });
}

/// The label under `req`'s pixel in `state`'s frame: none in a blend mode
/// that draws no labels.
fn pick(shared: &Shared, state: &TabState, req: &PickRequest) -> Result<PickReply, String> {
    let (Some(view), Some(labels)) = (&shared.labels, &state.labels) else {
        return Err(NO_LABELS.into());
    };
    let settings = state.settings(state.size);
    let label = if settings.blend == BlendMode::Composite {
        let table = labels.drawn();
        let found = view
            .scene
            .pick(&state.tf, &settings, &table, labels.mode, req.x, req.y)
            .map_err(|e| format!("pick: {e}"))?;
        found.map(|p| PickedLabel {
            value: p.value,
            name: table.get(p.value).map_or_else(String::new, |l| l.name.clone()),
            layer: p.layer,
            world: p.world,
            depth: p.depth,
        })
    } else {
        None
    };
    Ok(PickReply {
        kind: "pick",
        seq: req.seq,
        x: req.x,
        y: req.y,
        label,
    })
}

#[cfg(test)]
mod tests {
    //! The frame rules with measured costs chosen by the test, not by the
    //! clock (the socket tests in tests/server.rs check them over the wire).
    use super::*;
    use brickcast_core::phantom::phantom;

    fn tab() -> (Tab, VolumeInfo) {
        let v = phantom([16, 16, 16]).unwrap();
        let tf = brickcast_core::transfer::presets::preset("bone", v.value_range()).unwrap();
        let tab = Tab::new(Arc::new(tf), 85, 20.0);
        (tab, VolumeInfo::of(&v))
    }

    /// Applies an update, as [`Tab::receive`] does.
    fn update(tab: &mut Tab, info: &VolumeInfo, json: &str) {
        let ClientMessage::Update(u) = protocol::parse(json).unwrap() else {
            panic!("not an update: {json}")
        };
        tab.state = tab.state.apply(*u, info).unwrap();
        tab.dirty = true;
        tab.full_next = false;
    }

    /// Finishes `job` as if rendering and encoding it took `ms`.
    fn took(tab: &mut Tab, info: &VolumeInfo, job: &Job, ms: f64) {
        let done = job.done(Some(Ok(Encoded {
            bytes: Vec::new(),
            width: job.settings.width,
            height: job.settings.height,
            sample_distance: job.settings.sample_distance_mm(info),
            render_ms: ms,
            encode_ms: 0.0,
        })));
        tab.finish(done, Instant::now(), &Buffers::default());
    }

    #[test]
    fn a_full_label_frame_is_given_up_for_newer_input_and_cut_ones_are_not() {
        let v = phantom([16, 16, 16]).unwrap();
        let map = LabelMap::new([16; 3], vec![vec![1; 16 * 16 * 16]], *v.geometry()).unwrap();
        let table = LabelTable::with_palette([1]);
        let info = VolumeInfo::of(&v);
        let scene = LabelScene::new(v, map).unwrap();
        let (mut tab, _) = tab();
        tab.state = tab
            .state
            .clone()
            .with_labels(Some(protocol::TabLabels::new(table.clone(), LabelMode::Alone)));
        // Two strips of LABEL_STRIP_PIXELS.
        update(&mut tab, &info, r#"{"type":"update","seq":1,"size":[300,250]}"#);
        let preview = tab.next_job(&info).unwrap();
        assert!(preview.preview && preview.labels.is_some(), "{:?}", preview.kind);
        let labels = |job: &Job| job.labels.clone().unwrap();
        let (t, m) = labels(&preview);
        took(&mut tab, &info, &preview, 1.0);
        let full = tab.next_job(&info).unwrap();
        assert_eq!(full.kind, Kind::Frame(Plan::FULL));
        let whole = full.label_frame(&scene, &t, m).unwrap().unwrap();
        assert_eq!((whole.width, whole.height), (300, 250));
        assert!(
            whole == scene.render(&full.tf, &full.settings, &t, m).unwrap(),
            "strips are the whole frame"
        );
        // Newer input: the full frame is given up, a cut one still renders.
        tab.inputs.fetch_add(1, Ordering::Relaxed);
        assert!(full.superseded());
        assert_eq!(full.label_frame(&scene, &t, m), Ok(None));
        assert!(preview.label_frame(&scene, &t, m).unwrap().is_some());
        // A drag's full-quality frames (cheap enough) are never given up.
        took(&mut tab, &info, &full, 1.0);
        update(
            &mut tab,
            &info,
            r#"{"type":"update","seq":2,"interactive":true,"view":{"azimuth":30}}"#,
        );
        let drag = tab.next_job(&info).unwrap();
        assert_eq!((drag.kind, drag.may_give_up), (Kind::Frame(Plan::FULL), false));
        tab.inputs.fetch_add(1, Ordering::Relaxed);
        assert!(drag.superseded() && drag.label_frame(&scene, &t, m).unwrap().is_some());
    }

    #[test]
    fn a_preview_precedes_a_full_frame_unmeasured_or_predicted_slow_and_only_then() {
        let (mut tab, info) = tab();
        update(
            &mut tab,
            &info,
            r#"{"type":"update","seq":1,"size":[200,120],"render":{"blend":"average"}}"#,
        );
        // Not measured yet: a cut preview, then the full frame without more input.
        let preview = tab.next_job(&info).unwrap();
        assert_eq!((preview.preview, preview.settings.width), (true, 50), "{:?}", preview.kind);
        took(&mut tab, &info, &preview, 1.0);
        let full = tab.next_job(&info).unwrap();
        assert_eq!(
            (full.kind, full.preview, full.settings.width),
            (Kind::Frame(Plan::FULL), false, 200)
        );
        took(&mut tab, &info, &full, 10.0);
        assert!(tab.next_job(&info).is_none(), "nothing more without input");
        // Measured and cheap (predicted well under PREVIEW_ABOVE frame times): full at once.
        update(&mut tab, &info, r#"{"type":"update","seq":2,"view":{"azimuth":45}}"#);
        let job = tab.next_job(&info).unwrap();
        assert_eq!((job.kind, job.preview, job.seq), (Kind::Frame(Plan::FULL), false, 2));
        // Measured slow (a full frame took 40 target frame times): a preview again.
        took(&mut tab, &info, &job, 40.0 * 50.0);
        update(&mut tab, &info, r#"{"type":"update","seq":3,"view":{"azimuth":90}}"#);
        let job = tab.next_job(&info).unwrap();
        assert!(job.preview && job.settings.width < 200, "{:?}", job.kind);
        // Just under the limit: full at once; just over: a preview.
        for (predicted, preview) in [(0.99, false), (1.01, true)] {
            let (mut tab, info) = self::tab();
            let ms = predicted * PREVIEW_ABOVE * tab.pacer.target_ms();
            update(&mut tab, &info, r#"{"type":"update","seq":1,"size":[200,120]}"#);
            // The preview and the full frame after it, at the same cost per pixel.
            let first = tab.next_job(&info).unwrap();
            let (w, h) = (first.settings.width as f64, first.settings.height as f64);
            took(&mut tab, &info, &first, ms * w / 200.0 * h / 120.0);
            let full = tab.next_job(&info).unwrap();
            took(&mut tab, &info, &full, ms);
            update(&mut tab, &info, r#"{"type":"update","seq":2,"view":{"azimuth":45}}"#);
            let job = tab.next_job(&info).unwrap();
            assert_eq!(job.preview, preview, "predicted {predicted} × the limit");
        }
    }
}
