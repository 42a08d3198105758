//! Camera paths for movies: the turntable ([`turntable`]) and keyframed
//! paths ([`CameraPath`]), each giving the [`ViewSettings`] of frame `n`.
//!
//! A keyframe file is a JSON list
//! `[{"frame": 0, "azimuth": 0, "elevation": 10, "roll": 0, "zoom": 1, "dolly": 1, "pan": [0, 0]}, …]`.
//! `frame` is required and strictly increases; every other field is
//! optional and is its own track: between two keyframes that set it, a
//! field is interpolated linearly; before the first and after the last it
//! holds; a field no keyframe sets keeps the value of the base view (the
//! render options). Angles are interpolated as the numbers given, not the
//! short way round, so azimuth 0 → 720 spins twice. Values are checked as
//! the render options are ([`ViewSettings::validate`]), angles within
//! ±[`CameraPath::MAX_ANGLE`]; unknown fields are errors.

use serde::Deserialize;

use crate::camera::{CameraError, ViewSettings};

/// Frame `n` of `frames` of a turntable: `base` turned about the view-up
/// axis by `360° · n / frames` (frame `frames` would be frame 0 again, so
/// the movie loops), elevation and everything else kept.
pub fn turntable(base: &ViewSettings, n: u32, frames: u32) -> ViewSettings {
    ViewSettings {
        azimuth: base.azimuth + 360.0 * n as f64 / frames.max(1) as f64,
        ..*base
    }
}

/// Errors in a keyframe file.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CameraPathError {
    #[error("not a JSON list of keyframes: {0}")]
    Json(String),
    #[error("no keyframes: the list needs at least one")]
    Empty,
    #[error("{0} keyframes: at most {max}", max = CameraPath::MAX_KEYFRAMES)]
    TooMany(usize),
    #[error("keyframe {index}: frame {frame} must be below {max}", max = CameraPath::MAX_FRAMES)]
    FrameTooLarge { index: usize, frame: u64 },
    #[error("keyframe {index}: frame {frame} does not come after frame {previous} (frames must strictly increase)")]
    NotIncreasing { index: usize, frame: u64, previous: u64 },
    #[error("keyframe {index} (frame {frame}): {field} {value} is outside ±{max} degrees", max = CameraPath::MAX_ANGLE)]
    BadAngle {
        index: usize,
        frame: u64,
        field: &'static str,
        value: f64,
    },
    #[error("keyframe {index} (frame {frame}): {source}")]
    BadView { index: usize, frame: u64, source: CameraError },
}

/// One keyframe as the file gives it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Keyframe {
    pub frame: u64,
    pub azimuth: Option<f64>,
    pub elevation: Option<f64>,
    pub roll: Option<f64>,
    pub zoom: Option<f64>,
    pub dolly: Option<f64>,
    pub pan: Option<[f64; 2]>,
}

/// The interpolated fields, in [`Keyframe`] order (pan as two tracks).
const FIELDS: [&str; 7] = ["azimuth", "elevation", "roll", "zoom", "dolly", "pan x", "pan y"];

impl Keyframe {
    fn values(&self) -> [Option<f64>; 7] {
        let pan = self.pan.map(|p| (p[0], p[1]));
        [
            self.azimuth,
            self.elevation,
            self.roll,
            self.zoom,
            self.dolly,
            pan.map(|p| p.0),
            pan.map(|p| p.1),
        ]
    }
}

/// A validated keyframed path: per field, the keyframes that set it.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraPath {
    /// `tracks[f]`: `(frame, value)` of field `FIELDS[f]`, frames increasing.
    tracks: [Vec<(u64, f64)>; 7],
    last_frame: u64,
}

impl CameraPath {
    /// Most keyframes in a file.
    pub const MAX_KEYFRAMES: usize = 100_000;
    /// Keyframe frames are below this (a movie's frame limit).
    pub const MAX_FRAMES: u64 = 100_000;
    /// Largest angle magnitude accepted, degrees (a thousand turns).
    pub const MAX_ANGLE: f64 = 360_000.0;

    /// Parses and checks a keyframe file's text.
    pub fn from_json(text: &str) -> Result<CameraPath, CameraPathError> {
        let keys: Vec<Keyframe> = serde_json::from_str(text).map_err(|e| CameraPathError::Json(e.to_string()))?;
        CameraPath::new(&keys)
    }

    /// Checks `keys` (see the module doc) and builds the tracks.
    pub fn new(keys: &[Keyframe]) -> Result<CameraPath, CameraPathError> {
        if keys.is_empty() {
            return Err(CameraPathError::Empty);
        }
        if keys.len() > Self::MAX_KEYFRAMES {
            return Err(CameraPathError::TooMany(keys.len()));
        }
        let mut tracks: [Vec<(u64, f64)>; 7] = Default::default();
        for (index, k) in keys.iter().enumerate() {
            check_keyframe(index, k, index.checked_sub(1).map(|i| keys[i].frame))?;
            for (track, v) in tracks.iter_mut().zip(k.values()) {
                if let Some(v) = v {
                    track.push((k.frame, v));
                }
            }
        }
        Ok(CameraPath {
            tracks,
            last_frame: keys[keys.len() - 1].frame,
        })
    }

    /// The last keyframe's frame: a movie of this path has `last_frame + 1`
    /// frames unless told otherwise.
    pub fn last_frame(&self) -> u64 {
        self.last_frame
    }

    /// The view at `frame`: `base` with every field some keyframe sets
    /// replaced by its interpolated value.
    pub fn view_at(&self, frame: u64, base: &ViewSettings) -> ViewSettings {
        let at = |f: usize, default: f64| interpolate(&self.tracks[f], frame).unwrap_or(default);
        ViewSettings {
            azimuth: at(0, base.azimuth),
            elevation: at(1, base.elevation),
            roll: at(2, base.roll),
            zoom: at(3, base.zoom),
            dolly: at(4, base.dolly),
            pan: [at(5, base.pan[0]), at(6, base.pan[1])],
            ..*base
        }
    }
}

/// Frame order, angle limits and the view checks of one keyframe.
fn check_keyframe(index: usize, k: &Keyframe, previous: Option<u64>) -> Result<(), CameraPathError> {
    let frame = k.frame;
    if frame >= CameraPath::MAX_FRAMES {
        return Err(CameraPathError::FrameTooLarge { index, frame });
    }
    if let Some(previous) = previous.filter(|&p| frame <= p) {
        return Err(CameraPathError::NotIncreasing { index, frame, previous });
    }
    for (field, v) in FIELDS.iter().zip(k.values()).take(3) {
        if let Some(value) = v.filter(|v| v.is_finite() && v.abs() > CameraPath::MAX_ANGLE) {
            return Err(CameraPathError::BadAngle {
                index,
                frame,
                field,
                value,
            });
        }
    }
    // The same checks as the render options, on the fields this keyframe sets.
    let view = ViewSettings {
        azimuth: k.azimuth.unwrap_or(0.0),
        elevation: k.elevation.unwrap_or(0.0),
        roll: k.roll.unwrap_or(0.0),
        zoom: k.zoom.unwrap_or(1.0),
        dolly: k.dolly.unwrap_or(1.0),
        pan: k.pan.unwrap_or([0.0; 2]),
        ..ViewSettings::default()
    };
    view.validate().map_err(|source| CameraPathError::BadView { index, frame, source })
}

/// The track's value at `frame`: linear between the keyframes around it,
/// held before the first and after the last; `None` for an empty track.
fn interpolate(track: &[(u64, f64)], frame: u64) -> Option<f64> {
    let (first, last) = (track.first()?, track.last()?);
    if frame <= first.0 {
        return Some(first.1);
    }
    if frame >= last.0 {
        return Some(last.1);
    }
    // The first keyframe after `frame`; the one before it is at or before.
    let i = track.partition_point(|&(f, _)| f <= frame);
    let ((f0, v0), (f1, v1)) = (track[i - 1], track[i]);
    let t = (frame - f0) as f64 / (f1 - f0) as f64;
    Some(v0 + (v1 - v0) * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(json: &str) -> CameraPath {
        CameraPath::from_json(json).unwrap()
    }

    #[test]
    fn turntable_turns_once_and_keeps_the_rest() {
        let base = ViewSettings {
            azimuth: 30.0,
            elevation: 15.0,
            zoom: 2.0,
            ..Default::default()
        };
        assert_eq!(turntable(&base, 0, 8), base);
        let v = turntable(&base, 2, 8);
        assert_eq!((v.azimuth, v.elevation, v.zoom), (120.0, 15.0, 2.0));
    }

    #[test]
    fn fields_interpolate_linearly_as_numbers() {
        let p = path(r#"[{"frame": 0, "azimuth": 0, "zoom": 1}, {"frame": 10, "azimuth": 720, "pan": [1, -1]}, {"frame": 20, "zoom": 3}]"#);
        let base = ViewSettings {
            elevation: 12.0,
            roll: 5.0,
            ..Default::default()
        };
        let v = p.view_at(5, &base);
        // 0 → 720 passes 360, not the short way (which would stay at 0).
        assert_eq!(v.azimuth, 360.0);
        // zoom is set at frames 0 and 20 only: half way at 10.
        assert_eq!(p.view_at(10, &base).zoom, 2.0);
        assert_eq!(v.zoom, 1.5);
        // pan is set once: held before and after.
        assert_eq!(v.pan, [1.0, -1.0]);
        // Fields no keyframe sets keep the base view's.
        assert_eq!((v.elevation, v.roll, v.dolly), (12.0, 5.0, 1.0));
        // After the last keyframe every track holds.
        let end = p.view_at(1000, &base);
        assert_eq!((end.azimuth, end.zoom), (720.0, 3.0));
        assert_eq!(p.last_frame(), 20);
    }

    #[test]
    fn bad_files_are_errors_that_say_why() {
        let err = |json: &str| CameraPath::from_json(json).unwrap_err();
        assert_eq!(err("[]"), CameraPathError::Empty);
        assert!(matches!(err(r#"[{"frame": 0, "azimut": 3}]"#), CameraPathError::Json(m) if m.contains("azimut")));
        assert!(matches!(err(r#"[{"azimuth": 3}]"#), CameraPathError::Json(m) if m.contains("frame")));
        assert!(matches!(err(r#"[{"frame": -1}]"#), CameraPathError::Json(_)));
        assert!(matches!(err(r#"{"frame": 0}"#), CameraPathError::Json(_)));
        assert_eq!(
            err(r#"[{"frame": 5}, {"frame": 5}]"#),
            CameraPathError::NotIncreasing {
                index: 1,
                frame: 5,
                previous: 5
            }
        );
        assert!(matches!(err(r#"[{"frame": 100000}]"#), CameraPathError::FrameTooLarge { .. }));
        assert!(matches!(
            err(r#"[{"frame": 0, "roll": 1e9}]"#),
            CameraPathError::BadAngle { field: "roll", .. }
        ));
        assert!(matches!(
            err(r#"[{"frame": 0}, {"frame": 3, "zoom": 0}]"#),
            CameraPathError::BadView {
                index: 1,
                source: CameraError::BadZoom(_),
                ..
            }
        ));
        assert!(matches!(
            err(r#"[{"frame": 0, "pan": [0, 5000]}]"#),
            CameraPathError::BadView { .. }
        ));
        assert!(matches!(err(r#"[{"frame": 0, "dolly": -1}]"#), CameraPathError::BadView { .. }));
    }

    #[test]
    fn every_interpolated_view_is_valid() {
        // Linear between valid values stays valid (zoom, dolly > 0; pan bounded).
        let p = path(
            r#"[{"frame": 0, "zoom": 0.001, "dolly": 1000, "pan": [-1000, 1000]}, {"frame": 7, "zoom": 1000, "dolly": 0.001, "pan": [1000, -1000]}]"#,
        );
        for f in 0..10 {
            p.view_at(f, &ViewSettings::default()).validate().unwrap();
        }
    }
}
