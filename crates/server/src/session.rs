//! One browser tab: its state, its frame loop and coalescing.
//!
//! A tab has at most one frame in flight. Updates that arrive meanwhile are
//! merged into the tab's state (each replaces what it sets), so when the
//! frame is done the next one shows the latest state and a drag never
//! queues stale frames. What to render next, in order:
//! 1. a requested still (PNG, full quality, the size asked for);
//! 2. the state, if it changed: cut by the [`Pacer`] while `interactive`,
//!    full quality otherwise;
//! 3. the full-quality frame, [`REFINE_AFTER`] after the last cut frame when
//!    no input came (for clients that never send `interactive: false`).
//!
//! Rendering runs on tokio's blocking pool; the renderer itself serializes
//! frames of all tabs, so a tab waits there, never on an I/O thread.

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::extract::ws::{CloseFrame, Message, Utf8Bytes, WebSocket};
use brickcast_core::{RenderSettings, TransferFunction};
use tokio::sync::mpsc;

use crate::encode;
use crate::pacing::{Pacer, Plan};
use crate::protocol::{self, ClientMessage, FrameHeader, TabState};
use crate::Shared;

/// Quiet time after a cut frame before the full-quality one.
pub const REFINE_AFTER: Duration = Duration::from_millis(200);
/// Frames sent within this window give the `fps` of a frame's header.
const FPS_WINDOW: Duration = Duration::from_millis(1500);

/// What one render job was asked to do.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Frame(Plan),
    Still,
}

/// A finished job.
struct Done {
    kind: Kind,
    seq: u64,
    interactive: bool,
    full: [usize; 2],
    result: Result<Encoded, String>,
}

struct Encoded {
    bytes: Vec<u8>,
    width: usize,
    height: usize,
    sample_distance: f64,
    work: f64,
    render_ms: f64,
    encode_ms: f64,
}

/// Runs one tab until its socket closes.
pub(crate) async fn run(mut socket: WebSocket, shared: Arc<Shared>) {
    let mut tab = Tab {
        state: TabState::new(shared.default_tf.clone(), shared.config.jpeg_quality),
        pacer: Pacer::new(shared.config.target_fps),
        dirty: false,
        still: None,
        busy: false,
        refine_at: None,
        frames: 0,
        sent: VecDeque::new(),
    };
    let (done_tx, mut done_rx) = mpsc::channel::<Done>(1);
    loop {
        if !tab.busy {
            if let Some(job) = tab.next_job() {
                tab.busy = true;
                let shared = shared.clone();
                let tx = done_tx.clone();
                tokio::task::spawn_blocking(move || {
                    let done = job.run(&shared);
                    // The tab may be gone; then nobody wants the frame.
                    let _ = tx.blocking_send(done);
                });
            }
        }
        let refine = tab.refine_at.filter(|_| !tab.busy);
        tokio::select! {
            msg = socket.recv() => {
                let msg = match msg {
                    Some(Ok(msg)) => msg,
                    // Over the socket's size limit, or not WebSocket at all.
                    Some(Err(_)) => {
                        close(&mut socket, axum::extract::ws::close_code::SIZE, "message too large or malformed").await;
                        return;
                    }
                    None => return,
                };
                match msg {
                    Message::Text(text) => {
                        if let Err((seq, e)) = tab.receive(text.as_str(), &shared) {
                            if socket.send(Message::Text(protocol::error_message(seq, &e).into())).await.is_err() {
                                break;
                            }
                        }
                    }
                    Message::Binary(_) => {
                        let e = protocol::error_message(None, "binary messages are not accepted; send JSON text");
                        if socket.send(Message::Text(e.into())).await.is_err() {
                            break;
                        }
                    }
                    Message::Close(_) => break,
                    Message::Ping(_) | Message::Pong(_) => {}
                }
            }
            Some(done) = done_rx.recv() => {
                tab.busy = false;
                let out = tab.finish(done, Instant::now());
                if socket.send(out).await.is_err() {
                    break;
                }
            }
            _ = sleep_until(refine), if refine.is_some() => {
                tab.refine_at = None;
                tab.dirty = true;
                tab.state.interactive = false;
            }
        }
    }
    close(&mut socket, axum::extract::ws::close_code::NORMAL, "bye").await;
}

async fn close(socket: &mut WebSocket, code: u16, reason: &'static str) {
    let frame = CloseFrame {
        code,
        reason: Utf8Bytes::from_static(reason),
    };
    let _ = socket.send(Message::Close(Some(frame))).await;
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
    /// A still was asked for: its seq and size.
    still: Option<(u64, [usize; 2])>,
    busy: bool,
    /// When to render the full-quality frame after a cut one.
    refine_at: Option<Instant>,
    frames: u64,
    /// When the frames of the last [`FPS_WINDOW`] were sent.
    sent: VecDeque<Instant>,
}

struct Job {
    kind: Kind,
    tf: Arc<TransferFunction>,
    settings: RenderSettings,
    background: [f32; 3],
    jpeg_quality: u8,
    seq: u64,
    interactive: bool,
    full: [usize; 2],
}

impl Tab {
    /// Applies one client message; on error, the seq (if known) and why.
    fn receive(&mut self, text: &str, shared: &Shared) -> Result<(), (Option<u64>, String)> {
        match protocol::parse(text).map_err(|e| (None, e))? {
            ClientMessage::Update(u) => {
                let seq = u.seq;
                self.state = self.state.apply(*u, shared.renderer.info()).map_err(|e| (Some(seq), e))?;
                self.dirty = true;
                self.refine_at = None;
            }
            ClientMessage::Still(s) => {
                let size = s.size.unwrap_or(self.state.size);
                protocol::check_size(size).map_err(|e| (Some(s.seq), e))?;
                self.still = Some((s.seq, size));
            }
        }
        Ok(())
    }

    fn next_job(&mut self) -> Option<Job> {
        let s = &self.state;
        let job = |kind: Kind, size: [usize; 2], seq: u64| {
            let mut settings = s.settings(size);
            if let Kind::Frame(plan) = kind {
                // The sample distance is stretched in `Job::run`, where the
                // volume's default is known.
                (settings.width, settings.height) = plan.size(size[0], size[1]);
            }
            Job {
                kind,
                tf: s.tf.clone(),
                settings,
                background: s.render.background,
                jpeg_quality: s.jpeg_quality,
                seq,
                interactive: matches!(kind, Kind::Frame(p) if p != Plan::FULL),
                full: size,
            }
        };
        if let Some((seq, size)) = self.still.take() {
            return Some(job(Kind::Still, size, seq));
        }
        if self.dirty {
            self.dirty = false;
            let plan = if s.interactive { self.pacer.plan() } else { Plan::FULL };
            return Some(job(Kind::Frame(plan), s.size, s.seq));
        }
        None
    }

    /// The message for a finished job; schedules refinement after a cut frame.
    fn finish(&mut self, done: Done, now: Instant) -> Message {
        let enc = match done.result {
            Ok(e) => e,
            Err(e) => return Message::Text(protocol::error_message(Some(done.seq), &e).into()),
        };
        let (kind, mime, plan) = match done.kind {
            Kind::Frame(plan) => ("frame", "image/jpeg", plan),
            Kind::Still => ("still", "image/png", Plan::FULL),
        };
        if let Kind::Frame(_) = done.kind {
            self.pacer.observe(enc.work, enc.render_ms + enc.encode_ms);
            if plan != Plan::FULL && !self.dirty {
                self.refine_at = Some(now + REFINE_AFTER);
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
            interactive: done.interactive,
            scale: plan.scale,
            step: plan.step,
            sample_distance: enc.sample_distance,
            render_ms: enc.render_ms,
            encode_ms: enc.encode_ms,
            fps,
            mime,
        };
        Message::Binary(header.pack(&enc.bytes).into())
    }
}

impl Job {
    fn run(mut self, shared: &Shared) -> Done {
        let info = shared.renderer.info();
        let full_distance = self.settings.sample_distance_mm(info);
        let mut work = 1.0;
        if let Kind::Frame(plan) = self.kind {
            if plan.step > 1.0 {
                self.settings.sample_distance = Some(full_distance * plan.step);
                // A coarser step must still be valid (it is at most the
                // volume's diagonal); if not, keep the tab's own.
                if self.settings.validate(info).is_err() {
                    self.settings.sample_distance = Some(full_distance);
                }
            }
            let step = self.settings.sample_distance_mm(info) / full_distance;
            work = (self.settings.width * self.settings.height) as f64 / (self.full[0] * self.full[1]) as f64 / step;
        }
        let t0 = Instant::now();
        let result = shared.renderer.render(&self.tf, &self.settings).map_err(|e| e.to_string());
        let render_ms = t0.elapsed().as_secs_f64() * 1e3;
        let result = result.and_then(|image| {
            let t1 = Instant::now();
            let bytes = match self.kind {
                Kind::Frame(_) => encode::jpeg(&image, self.background, self.jpeg_quality)?,
                Kind::Still => encode::png(&image, self.background)?,
            };
            Ok(Encoded {
                bytes,
                width: image.width,
                height: image.height,
                sample_distance: self.settings.sample_distance_mm(info),
                work,
                render_ms,
                encode_ms: t1.elapsed().as_secs_f64() * 1e3,
            })
        });
        Done {
            kind: self.kind,
            seq: self.seq,
            interactive: self.interactive,
            full: self.full,
            result,
        }
    }
}
