//! Progressive refinement: how much to cut a frame while the user drags.
//!
//! While input is `interactive` the viewer renders a cheaper frame, chosen to
//! hold a frame-time target (default 50 ms, 20 fps); when input stops it
//! renders the full-quality frame. The work of a frame is modelled as
//! `cost_full · scale² / step`: `scale` shrinks both image edges (the browser
//! stretches the frame back to the canvas), `step` multiplies the sample
//! distance (the classification table corrects opacity for it, so the image
//! only gets coarser, not more transparent). Resolution is given up first;
//! the sample distance grows only once a frame must cost less than
//! [`COARSEN_BELOW`] of a full one, because a larger step also blurs edges
//! along the ray.
//!
//! The cost is estimated from every frame (interactive or not), per blend
//! mode and shading, and smoothed, so one slow frame (another tab
//! rendering, the machine busy) does not halve the resolution of the next.

use brickcast_core::labels::LabelMode;
use brickcast_core::BlendMode;

/// Smallest image scale (per edge) an interactive frame is cut to.
pub const MIN_SCALE: f64 = 0.25;
/// Largest sample-distance multiplier of an interactive frame.
pub const MAX_STEP: f64 = 2.5;
/// Work fraction below which the sample distance starts to grow.
pub const COARSEN_BELOW: f64 = 0.35;

/// How one frame is cut.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plan {
    /// Multiplies both image edges, in [`MIN_SCALE`], 1].
    pub scale: f64,
    /// Multiplies the sample distance, in [1, [`MAX_STEP`]].
    pub step: f64,
}

impl Plan {
    pub const FULL: Plan = Plan { scale: 1.0, step: 1.0 };

    /// The plan that does about `work` (∈ (0, 1]) of a full frame's work.
    pub fn for_work(work: f64) -> Plan {
        let work = work.clamp(1e-4, 1.0);
        let step = (COARSEN_BELOW / work).clamp(1.0, MAX_STEP);
        let scale = (work * step).sqrt().clamp(MIN_SCALE, 1.0);
        Plan { scale, step }
    }

    /// Fraction of a full frame's work this plan does for a `w`×`h` image
    /// (using the rounded edges actually rendered).
    pub fn work(&self, w: usize, h: usize) -> f64 {
        let (sw, sh) = self.size(w, h);
        (sw * sh) as f64 / (w * h) as f64 / self.step
    }

    /// The image size this plan renders for a `w`×`h` request.
    pub fn size(&self, w: usize, h: usize) -> (usize, usize) {
        let s = |n: usize| ((n as f64 * self.scale).round() as usize).clamp(1, n);
        (s(w), s(h))
    }
}

/// What frames of similar cost share: blend mode, shading and the label
/// mode of frames drawn with labels (a MIP frame costs several times a
/// composite one, which stops rays early; a label frame, marched by core's
/// exact label render, many times a plain one).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CostClass {
    pub blend: BlendMode,
    pub shading: bool,
    /// `Some` when the frame is drawn with labels.
    pub labels: Option<LabelMode>,
}

/// Number of [`CostClass`]es.
const CLASSES: usize = 32;

impl CostClass {
    fn slot(self) -> usize {
        let b = match self.blend {
            BlendMode::Composite => 0,
            BlendMode::Mip => 1,
            BlendMode::MinIp => 2,
            BlendMode::Average => 3,
        };
        let l = match self.labels {
            None => 0,
            Some(LabelMode::Alone) => 1,
            Some(LabelMode::Fused) => 2,
            Some(LabelMode::Colorize) => 3,
        };
        8 * l + 2 * b + self.shading as usize
    }
}

/// Per-tab frame-time controller.
///
/// Frame cost is modelled as `unit · megapixels / sample distance (mm)`, one
/// `unit` per [`CostClass`], so that a new canvas size or quality setting
/// does not need new measurements.
#[derive(Clone, Debug)]
pub struct Pacer {
    target_ms: f64,
    /// Smoothed ms · mm / Mpx, per cost class.
    unit: [Option<f64>; CLASSES],
}

impl Pacer {
    pub fn new(target_fps: f64) -> Self {
        Pacer {
            target_ms: 1000.0 / target_fps.clamp(1.0, 240.0),
            unit: [None; CLASSES],
        }
    }

    pub fn target_ms(&self) -> f64 {
        self.target_ms
    }

    /// Predicted time of a full-quality `w`×`h` frame at `sample_distance` mm.
    pub fn full_ms(&self, class: CostClass, w: usize, h: usize, sample_distance: f64) -> Option<f64> {
        self.unit[class.slot()].map(|u| u * (w * h) as f64 * 1e-6 / sample_distance)
    }

    /// The plan for a cut frame. Before any measurement of this class it
    /// guesses a quarter-resolution frame (1/16 of the work), cheap enough to
    /// learn from.
    pub fn plan(&self, class: CostClass, w: usize, h: usize, sample_distance: f64) -> Plan {
        match self.full_ms(class, w, h, sample_distance) {
            None => Plan {
                scale: MIN_SCALE,
                step: 1.0,
            },
            Some(c) => Plan::for_work(self.target_ms / c),
        }
    }

    /// Records that a `w`×`h` frame sampled every `sample_distance` mm took `ms`.
    pub fn observe(&mut self, class: CostClass, w: usize, h: usize, sample_distance: f64, ms: f64) {
        let mpx = (w * h) as f64 * 1e-6;
        if !(ms.is_finite() && ms >= 0.0 && mpx > 0.0 && sample_distance > 0.0) {
            return;
        }
        let estimate = ms * sample_distance / mpx;
        let slot = &mut self.unit[class.slot()];
        *slot = Some(match *slot {
            None => estimate,
            // Exponential smoothing: half the weight on the newest frame.
            Some(u) => 0.5 * u + 0.5 * estimate,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_quality_when_cheap_and_cut_when_expensive() {
        assert_eq!(Plan::for_work(1.0), Plan::FULL);
        assert_eq!(Plan::for_work(5.0), Plan::FULL);
        // A quarter of the work: resolution first, the step barely grows.
        let p = Plan::for_work(0.25);
        assert!(p.scale < 0.7 && p.step < 1.5, "{p:?}");
        // Far too expensive: both at their limits.
        let p = Plan::for_work(1e-3);
        assert_eq!(
            p,
            Plan {
                scale: MIN_SCALE,
                step: MAX_STEP
            }
        );
    }

    #[test]
    fn plan_work_matches_the_request_until_the_limits() {
        for w in [0.9, 0.5, 0.3, 0.2, 0.1] {
            let p = Plan::for_work(w);
            let got = p.work(1000, 1000);
            assert!((got - w).abs() < 0.01 * w + 2e-3, "{w} → {p:?} does {got}");
        }
    }

    #[test]
    fn pacer_converges_to_the_target_per_cost_class() {
        let composite = CostClass {
            blend: BlendMode::Composite,
            shading: true,
            labels: None,
        };
        let mip = CostClass {
            blend: BlendMode::Mip,
            shading: true,
            labels: None,
        };
        let fused = CostClass {
            labels: Some(LabelMode::Fused),
            ..composite
        };
        // A full 512² frame at 0.5 mm costs 200 ms, proportional to pixels / step.
        let cost = |p: Plan| 200.0 * p.work(512, 512);
        let mut pacer = Pacer::new(20.0);
        assert_eq!(
            pacer.plan(composite, 512, 512, 0.5),
            Plan {
                scale: MIN_SCALE,
                step: 1.0
            }
        );
        let mut ms = 0.0;
        for _ in 0..8 {
            let p = pacer.plan(composite, 512, 512, 0.5);
            let (w, h) = p.size(512, 512);
            ms = cost(p);
            pacer.observe(composite, w, h, 0.5 * p.step, ms);
        }
        assert!((ms - 50.0).abs() < 5.0, "{ms}");
        // The model carries over to another size and sample distance.
        let predicted = pacer.full_ms(composite, 1024, 512, 1.0).unwrap();
        assert!((predicted - 200.0).abs() < 10.0, "{predicted}");
        // Another class starts from scratch, labelled frames too.
        assert_eq!(pacer.full_ms(mip, 512, 512, 0.5), None);
        assert_eq!(pacer.full_ms(fused, 512, 512, 0.5), None);
        // Bad measurements are ignored.
        pacer.observe(composite, 512, 512, 0.5, f64::NAN);
        pacer.observe(composite, 0, 512, 0.5, 10.0);
        assert!((pacer.full_ms(composite, 512, 512, 0.5).unwrap() - 200.0).abs() < 10.0);
    }

    #[test]
    fn sizes_are_at_least_one_pixel() {
        let p = Plan {
            scale: MIN_SCALE,
            step: 1.0,
        };
        assert_eq!(p.size(2, 1), (1, 1));
        assert_eq!(p.size(800, 600), (200, 150));
    }
}
