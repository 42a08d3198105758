//! Who renders next: tabs' frames before the strips of stills.
//!
//! The renderer does one frame at a time and cannot interrupt one, so a
//! 4096² still rendered whole would hold it for seconds and stall every
//! other tab's frames. A still is therefore rendered in strips of rows
//! ([`STRIP_PIXELS`] each; core's `render_rows`, bit for bit the whole
//! image's rows), and every render takes a [`Turn`] here first: a waiting
//! frame goes before a strip, so a frame waits for at most the one strip
//! in flight; but after [`FRAMES_PER_STRIP`] frames in a row a waiting strip
//! goes, so a still finishes even while other tabs drag.

use std::sync::{Condvar, Mutex, MutexGuard};

use brickcast_core::render::VolumeInfo;
use brickcast_core::{Image, RenderError, RenderSettings, Renderer, TransferFunction};

/// Pixels of one strip of a still: a default-size (512²) frame's worth.
pub const STRIP_PIXELS: usize = 512 * 512;
/// Frames that may go before a waiting strip, in a row.
pub const FRAMES_PER_STRIP: usize = 4;

/// The rows of each strip of a `width` × `height` still, top to bottom.
pub fn strips(width: usize, height: usize) -> impl Iterator<Item = std::ops::Range<usize>> {
    let rows = (STRIP_PIXELS / width.max(1)).max(1);
    (0..height).step_by(rows).map(move |y| y..(y + rows).min(height))
}

/// Renders a still in strips, each on its turn: the image of
/// [`Renderer::render`], bit for bit. `Ok(None)` when `gone` says, at a
/// strip's turn, that nobody wants the still any more (its tab left): the
/// rest is not rendered.
pub fn still(
    renderer: &Renderer,
    lanes: &Lanes,
    tf: &TransferFunction,
    settings: &RenderSettings,
    gone: &dyn Fn() -> bool,
) -> Result<Option<Image>, RenderError> {
    still_with(
        lanes,
        renderer.info(),
        settings,
        |rows| renderer.render_rows(tf, settings, rows),
        gone,
    )
}

/// [`still`] for any renderer of rows: `render_rows(rows)` must give rows
/// `rows` of the frame `settings` describe (core's label render too).
pub fn still_with<E: From<RenderError>>(
    lanes: &Lanes,
    info: &VolumeInfo,
    settings: &RenderSettings,
    render_rows: impl Fn(std::ops::Range<usize>) -> Result<Image, E>,
    gone: &dyn Fn() -> bool,
) -> Result<Option<Image>, E> {
    let (w, h) = (settings.width, settings.height);
    settings.validate(info)?;
    let mut image = Image::try_new(w, h)?;
    for rows in strips(w, h) {
        let strip = {
            let _turn = lanes.strip();
            if gone() {
                return Ok(None);
            }
            render_rows(rows.clone())?
        };
        image.pixels[rows.start * w..rows.end * w].copy_from_slice(&strip.pixels);
    }
    Ok(Some(image))
}

/// The renderer's queue (one per viewer).
#[derive(Default)]
pub struct Lanes {
    state: Mutex<State>,
    changed: Condvar,
}

#[derive(Default)]
struct State {
    /// A frame or strip is rendering.
    busy: bool,
    frames_waiting: usize,
    strips_waiting: usize,
    /// Frames rendered since the last strip.
    frames_in_a_row: usize,
}

/// The right to render, until dropped.
pub struct Turn<'a> {
    lanes: &'a Lanes,
    frame: bool,
}

impl Lanes {
    fn lock(&self) -> MutexGuard<'_, State> {
        // A panic while holding the lock leaves consistent counts (every
        // change is one statement): go on.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn wait<'a>(&self, s: MutexGuard<'a, State>) -> MutexGuard<'a, State> {
        self.changed.wait(s).unwrap_or_else(|e| e.into_inner())
    }

    /// A turn for a tab's frame: as soon as nothing renders, unless a strip
    /// waits after [`FRAMES_PER_STRIP`] frames in a row.
    pub fn frame(&self) -> Turn<'_> {
        let mut s = self.lock();
        s.frames_waiting += 1;
        while s.busy || (s.strips_waiting > 0 && s.frames_in_a_row >= FRAMES_PER_STRIP) {
            s = self.wait(s);
        }
        s.frames_waiting -= 1;
        s.busy = true;
        Turn { lanes: self, frame: true }
    }

    /// A turn for a strip of a still: when nothing renders and no frame
    /// waits, or after [`FRAMES_PER_STRIP`] frames in a row.
    pub fn strip(&self) -> Turn<'_> {
        let mut s = self.lock();
        s.strips_waiting += 1;
        while s.busy || (s.frames_waiting > 0 && s.frames_in_a_row < FRAMES_PER_STRIP) {
            s = self.wait(s);
        }
        s.strips_waiting -= 1;
        s.busy = true;
        Turn { lanes: self, frame: false }
    }
}

impl Drop for Turn<'_> {
    fn drop(&mut self) {
        let mut s = self.lanes.lock();
        s.busy = false;
        s.frames_in_a_row = if self.frame { s.frames_in_a_row.saturating_add(1) } else { 0 };
        drop(s);
        // Frames and strips wait on the same condition: wake all, the rule
        // above picks.
        self.lanes.changed.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::{mpsc, Arc};
    use std::time::Duration;

    #[test]
    fn strips_cover_the_rows_once_in_order() {
        let all: Vec<_> = strips(4096, 4096).collect();
        assert_eq!(all.len(), 64);
        assert!(all.iter().all(|r| r.len() == 64));
        for (w, h) in [(4096, 4095), (1, 1), (7, 3), (513, 1000), (100_000, 3)] {
            let all: Vec<_> = strips(w, h).collect();
            assert_eq!(all.first().map(|r| r.start), Some(0));
            assert_eq!(all.last().map(|r| r.end), Some(h));
            assert!(all.windows(2).all(|p| p[0].end == p[1].start), "{w}×{h}");
            assert!(all.iter().all(|r| !r.is_empty() && r.len() * w <= STRIP_PIXELS.max(w)), "{w}×{h}");
        }
    }

    /// Thread `name` takes a turn (`frame` or strip) and records its place.
    fn take(lanes: &Arc<Lanes>, order: &Arc<Mutex<Vec<&'static str>>>, name: &'static str, frame: bool) -> std::thread::JoinHandle<()> {
        let (lanes, order) = (lanes.clone(), order.clone());
        std::thread::spawn(move || {
            let _turn = if frame { lanes.frame() } else { lanes.strip() };
            order.lock().unwrap().push(name);
        })
    }

    /// Waits until `frames` threads wait for a frame turn and `strips` for a strip's.
    fn waiting(lanes: &Lanes, frames: usize, strips: usize) {
        loop {
            let s = lanes.lock();
            if (s.frames_waiting, s.strips_waiting) == (frames, strips) {
                return;
            }
            drop(s);
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    #[test]
    fn a_waiting_frame_goes_before_a_strip_but_not_forever() {
        let lanes = Arc::new(Lanes::default());
        let order = Arc::new(Mutex::new(Vec::new()));
        // A strip renders; a frame and another strip come.
        let first = lanes.strip();
        let strip = take(&lanes, &order, "strip", false);
        let frame = take(&lanes, &order, "frame", true);
        waiting(&lanes, 1, 1);
        drop(first);
        frame.join().unwrap();
        strip.join().unwrap();
        assert_eq!(*order.lock().unwrap(), ["frame", "strip"]);
        // Frames keep coming: after FRAMES_PER_STRIP of them the strip goes.
        order.lock().unwrap().clear();
        let busy = lanes.frame();
        let strip = take(&lanes, &order, "strip", false);
        let frames: Vec<_> = (0..FRAMES_PER_STRIP + 2).map(|_| take(&lanes, &order, "frame", true)).collect();
        waiting(&lanes, FRAMES_PER_STRIP + 2, 1);
        drop(busy);
        strip.join().unwrap();
        frames.into_iter().for_each(|t| t.join().unwrap());
        let order = order.lock().unwrap();
        let at = order.iter().position(|n| *n == "strip").unwrap();
        // The frame that was rendering counts: the strip is FRAMES_PER_STRIP - 1 frames later.
        assert_eq!(at, FRAMES_PER_STRIP - 1, "{order:?}");
    }

    #[test]
    fn a_still_in_strips_is_the_whole_image() {
        let v = brickcast_core::phantom::phantom([24, 20, 22]).unwrap();
        let tf = brickcast_core::transfer::presets::preset("bone", v.value_range()).unwrap();
        let r = Renderer::with_options(&v, Default::default()).unwrap();
        // 374 rows a strip: two whole strips and a part.
        let s = RenderSettings {
            width: 700,
            height: 900,
            ..Default::default()
        };
        assert_eq!(strips(700, 900).count(), 3);
        let lanes = Lanes::default();
        assert!(still(&r, &lanes, &tf, &s, &|| false).unwrap().unwrap() == r.render(&tf, &s).unwrap());
        assert_eq!(still(&r, &lanes, &tf, &s, &|| true), Ok(None));
        let bad = RenderSettings { width: 0, ..s };
        assert_eq!(still(&r, &lanes, &tf, &bad, &|| false), Err(RenderError::BadSize(0, 900)));
        assert!(!lanes.lock().busy, "every turn was given back");
    }

    #[test]
    fn one_turn_at_a_time() {
        let lanes = Arc::new(Lanes::default());
        let inside = Arc::new(AtomicUsize::new(0));
        let (tx, rx) = mpsc::channel();
        let threads: Vec<_> = (0..8)
            .map(|i| {
                let (lanes, inside, tx) = (lanes.clone(), inside.clone(), tx.clone());
                std::thread::spawn(move || {
                    for _ in 0..50 {
                        let _turn = if i % 2 == 0 { lanes.frame() } else { lanes.strip() };
                        tx.send(inside.fetch_add(1, Ordering::SeqCst)).unwrap();
                        inside.fetch_sub(1, Ordering::SeqCst);
                    }
                })
            })
            .collect();
        threads.into_iter().for_each(|t| t.join().unwrap());
        drop(tx);
        assert!(rx.iter().all(|n| n == 0), "two turns at once");
    }
}
