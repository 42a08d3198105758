//! The WebSocket protocol: what a tab may say, and how it is checked.
//!
//! Client → server: text messages of at most [`MAX_MESSAGE_BYTES`], one JSON
//! object each, tagged by `type`:
//!
//! * `update`: changes this tab's state. Every section is optional and
//!   replaces the section whole; `interactive: true` asks for a cheap frame
//!   (the user is dragging), `false` (the default) for a full-quality one.
//!   ```json
//!   {"type": "update", "seq": 7, "interactive": true, "size": [800, 600],
//!    "view": {"projection": "orthographic", "zoom": 1.2, "orientation": [[1,0,0],[0,1,0],[0,0,1]], "pan": [0, 0]},
//!    "tf": {"colors": [[-1000, 0, 0, 0], [300, 0.9, 0.8, 0.6]], "opacities": [[150, 0], [700, 0.8]], "unit_distance": 1},
//!    "render": {"blend": "composite", "shading": true, "sample_distance": null, "background": [0, 0, 0],
//!               "lighting": {"ambient": 0.2, "diffuse": 0.8, "specular": 0.4, "specular_power": 32}},
//!    "clipping": {"crop": [[-50, -50, -50], [50, 50, 50]], "plane": null},
//!    "jpeg_quality": 85}
//!   ```
//!   `view` is core's `ViewSettings`, `clipping` core's `Clipping` (world
//!   LPS mm), with the same field names and checks. `render.lighting`
//!   (each coefficient optional, VTK's ranges: [`MAX_COEFFICIENT`],
//!   [`MAX_SPECULAR_POWER`]) overrides the transfer function's material;
//!   what it leaves out comes from the function, else core's default.
//! * `still`: `{"type": "still", "seq": 8, "size": [2048, 2048]}` renders
//!   the current state at full quality (`size` defaults to the tab's) as PNG.
//! * with a label map (`brickcast view --labels`), `update` takes a
//!   `labels` section of edits to the tab's own label table
//!   ([`LabelUpdate`]: mode, solo, per-label visibility, opacity, colour;
//!   unknown labels and values out of range are refused), and
//!   `{"type": "pick", "seq": 9, "x": 310, "y": 200}` asks which label is
//!   under that pixel of the tab's frame; the answer is a text message
//!   `{"type": "pick", "seq": 9, "x": 310, "y": 200, "label": {"value": 3,
//!   "name": "liver", "layer": 0, "world": [x, y, z], "depth": d} | null}`
//!   ([`PickReply`]; core's `LabelScene::pick`, on the frame's own rays).
//!
//! Server → client: binary frames `[u32 LE n][n bytes of JSON header][image]`
//! (header: [`FrameHeader`]), and text errors
//! `{"type": "error", "seq": 7, "message": "…"}`. A rejected message changes
//! nothing; the tab keeps its previous state and its connection.

use std::sync::Arc;

use brickcast_core::interpolate::Interpolation;
use brickcast_core::labels::{LabelError, LabelMode, LabelTable};
use brickcast_core::ray::Clipping;
use brickcast_core::render::VolumeInfo;
use brickcast_core::settings;
use brickcast_core::shading::GradientEstimator;
use brickcast_core::transfer::LightingOptions;
use brickcast_core::{BlendMode, RenderSettings, TransferFunction, ViewSettings};
use serde::{Deserialize, Serialize};

/// Largest client message accepted, bytes.
pub const MAX_MESSAGE_BYTES: usize = 64 * 1024;
/// Largest image edge a tab may ask for (frames and stills).
pub const MAX_EDGE: usize = 4096;
/// Most control points in each of a transfer function's two lists.
pub const MAX_TF_POINTS: usize = 256;
/// Sample distances are accepted within these multiples of the smallest voxel spacing.
pub const SAMPLE_DISTANCE_RANGE: (f64, f64) = (1.0 / 16.0, 16.0);

/// Largest ambient, diffuse and specular coefficient (VTK's `vtkVolumeProperty` range).
pub const MAX_COEFFICIENT: f32 = 1.0;
/// Largest specular power (VTK's range).
pub const MAX_SPECULAR_POWER: f32 = 128.0;

/// One client message.
#[derive(Debug, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub enum ClientMessage {
    Update(Box<Update>),
    Still(Still),
    Pick(PickRequest),
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Update {
    /// Echoed in the header of the frame that shows this update.
    #[serde(default)]
    pub seq: u64,
    #[serde(default)]
    pub interactive: bool,
    pub size: Option<[usize; 2]>,
    pub view: Option<ViewSettings>,
    pub tf: Option<TransferJson>,
    pub render: Option<RenderOptions>,
    pub clipping: Option<Clipping>,
    pub jpeg_quality: Option<u8>,
    /// Edits of the tab's label table and mode (only with a label map).
    pub labels: Option<LabelUpdate>,
}

/// Edits of a tab's labels, each optional: `{"mode": "alone", "solo": 3,
/// "edits": [{"value": 2, "visible": false, "opacity": 0.5, "color": [1, 0, 0]}]}`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelUpdate {
    pub mode: Option<LabelMode>,
    /// Show only this label; 0 shows every visible label again.
    pub solo: Option<u16>,
    #[serde(default)]
    pub edits: Vec<LabelEdit>,
}

/// One label's new visibility, opacity or colour (linear RGB in [0, 1]).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelEdit {
    pub value: u16,
    pub visible: Option<bool>,
    pub opacity: Option<f32>,
    pub color: Option<[f32; 3]>,
}

/// Which label is under pixel (`x`, `y`) of the tab's frame (its `size`,
/// origin top left); answered by a [`PickReply`].
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PickRequest {
    #[serde(default)]
    pub seq: u64,
    pub x: usize,
    pub y: usize,
}

/// The answer to a [`PickRequest`]: the label, or `null` where the pixel
/// shows none.
#[derive(Debug, Serialize)]
pub struct PickReply {
    #[serde(rename = "type")]
    pub kind: &'static str,
    pub seq: u64,
    pub x: usize,
    pub y: usize,
    pub label: Option<PickedLabel>,
}

#[derive(Debug, Serialize)]
pub struct PickedLabel {
    pub value: u16,
    pub name: String,
    pub layer: usize,
    /// Where the pixel's ray enters the label, world LPS mm.
    pub world: [f64; 3],
    /// How far along the ray, mm.
    pub depth: f64,
}

/// A tab's labels: its own copy of the table (edits are per tab), the mode
/// and the solo label.
#[derive(Clone, Debug)]
pub struct TabLabels {
    pub table: Arc<LabelTable>,
    pub mode: LabelMode,
    /// Only this label is drawn (its own visibility aside).
    pub solo: Option<u16>,
}

impl TabLabels {
    pub fn new(table: LabelTable, mode: LabelMode) -> Self {
        TabLabels {
            table: Arc::new(table),
            mode,
            solo: None,
        }
    }

    /// The table frames draw: every label but the solo one hidden, if one is.
    pub fn drawn(&self) -> Arc<LabelTable> {
        let Some(solo) = self.solo else { return self.table.clone() };
        let mut t = (*self.table).clone();
        let hide: Vec<u16> = t.iter().filter(|&(v, l)| v != solo && l.visible).map(|(v, _)| v).collect();
        for v in hide {
            let mut l = t.get(v).expect("listed").clone();
            l.visible = false;
            t.insert(v, l).expect("a valid label stays valid hidden");
        }
        let mut l = t.get(solo).expect("solo is checked to be in the table").clone();
        l.visible = true;
        t.insert(solo, l).expect("a valid label stays valid shown");
        Arc::new(t)
    }

    /// These labels with `u` applied, or why not (nothing is applied then).
    pub fn apply(&self, u: LabelUpdate) -> Result<TabLabels, String> {
        let mut next = self.clone();
        let known = |v: u16| self.table.get(v).is_some();
        if let Some(m) = u.mode {
            next.mode = m;
        }
        match u.solo {
            Some(0) => next.solo = None,
            Some(v) if !known(v) => return Err(format!("labels.solo: label {v} is not in the label map")),
            Some(v) => next.solo = Some(v),
            None => {}
        }
        if !u.edits.is_empty() {
            let mut table = (*self.table).clone();
            for (i, e) in u.edits.into_iter().enumerate() {
                let at = format!("labels.edits[{i}]");
                let Some(old) = table.get(e.value) else {
                    return Err(if e.value == 0 {
                        format!("{at}: label 0 is the background and cannot be drawn")
                    } else {
                        format!("{at}: label {} is not in the label map", e.value)
                    });
                };
                let mut l = old.clone();
                l.visible = e.visible.unwrap_or(l.visible);
                l.opacity = e.opacity.unwrap_or(l.opacity);
                l.color = e.color.unwrap_or(l.color);
                // Core's checks: colour components and opacity in [0, 1], finite.
                table.insert(e.value, l).map_err(|err| match err {
                    LabelError::BadTable(m) => format!("{at}: {m}"),
                    other => format!("{at}: {other}"),
                })?;
            }
            next.table = Arc::new(table);
        }
        Ok(next)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Still {
    #[serde(default)]
    pub seq: u64,
    pub size: Option<[usize; 2]>,
}

/// A transfer function as core's JSON: values in data units (HU for CT),
/// with gradient opacity, shading and lighting when it has them.
pub use brickcast_core::transfer::TransferJson;

/// Builds a client's transfer function: at most [`MAX_TF_POINTS`] points
/// per function, then core's checks of order and ranges.
pub fn build_tf(tf: &TransferJson) -> Result<TransferFunction, String> {
    let most = tf.colors.len().max(tf.opacities.len()).max(tf.gradient_opacities.len());
    if most > MAX_TF_POINTS {
        return Err(format!("transfer function: at most {MAX_TF_POINTS} points per function"));
    }
    tf.build().map_err(|e| format!("transfer function: {e}"))
}

/// How samples are taken and combined, and the background they go over.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RenderOptions {
    pub blend: BlendMode,
    pub shading: bool,
    pub gradient: GradientEstimator,
    /// `"linear"` or `"nearest"`.
    pub interpolation: Interpolation,
    /// Millimetres; `None`: half the smallest voxel spacing.
    pub sample_distance: Option<f64>,
    pub jitter: bool,
    /// Colour behind the volume, components in [0, 1].
    pub background: [f32; 3],
    /// Lighting the user set; what is `None` comes from the transfer function.
    pub lighting: LightingOptions,
}

/// Checks a tab's lighting against VTK's ranges.
fn check_lighting(l: &LightingOptions) -> Result<(), String> {
    let fields = [
        ("ambient", l.ambient, MAX_COEFFICIENT),
        ("diffuse", l.diffuse, MAX_COEFFICIENT),
        ("specular", l.specular, MAX_COEFFICIENT),
        ("specular_power", l.specular_power, MAX_SPECULAR_POWER),
    ];
    for (name, value, max) in fields {
        if let Some(v) = value {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return Err(format!("render.lighting.{name} {v} is outside [0, {max}]"));
            }
        }
    }
    Ok(())
}

impl Default for RenderOptions {
    fn default() -> Self {
        let s = RenderSettings::default();
        RenderOptions {
            blend: s.blend,
            shading: s.shading,
            gradient: s.gradient,
            interpolation: s.interpolation,
            sample_distance: s.sample_distance,
            jitter: s.jitter,
            background: [0.0; 3],
            lighting: LightingOptions::default(),
        }
    }
}

/// Everything a tab has set: the latest accepted state.
#[derive(Clone, Debug)]
pub struct TabState {
    pub size: [usize; 2],
    pub view: ViewSettings,
    pub tf: std::sync::Arc<TransferFunction>,
    pub render: RenderOptions,
    pub clipping: Clipping,
    pub jpeg_quality: u8,
    /// The `seq` of the latest accepted update.
    pub seq: u64,
    pub interactive: bool,
    /// `None` when the volume has no label map.
    pub labels: Option<TabLabels>,
}

impl TabState {
    pub fn new(tf: std::sync::Arc<TransferFunction>, jpeg_quality: u8) -> Self {
        TabState {
            size: [512, 512],
            view: ViewSettings::default(),
            tf,
            render: RenderOptions::default(),
            clipping: Clipping::default(),
            jpeg_quality,
            seq: 0,
            interactive: false,
            labels: None,
        }
    }

    /// This state with labels (the viewer's defaults).
    pub fn with_labels(mut self, labels: Option<TabLabels>) -> Self {
        self.labels = labels;
        self
    }

    /// The full-quality settings of this state at `size`, unchecked
    /// ([`TabState::apply`] validates them; interactive frames adjust them).
    pub fn settings(&self, size: [usize; 2]) -> RenderSettings {
        settings::RenderOptions {
            size,
            blend: self.render.blend,
            sample_distance: self.render.sample_distance,
            shading: Some(self.render.shading),
            lighting: self.render.lighting,
            gradient: self.render.gradient,
            interpolation: self.render.interpolation,
            jitter: self.render.jitter,
            clipping: self.clipping,
            view: self.view,
            ..Default::default()
        }
        .to_settings(&self.tf)
    }

    /// This state with `u` applied, if the result is valid; otherwise an
    /// error for the client and no change.
    pub fn apply(&self, u: Update, info: &VolumeInfo) -> Result<TabState, String> {
        let mut next = self.clone();
        if let Some(size) = u.size {
            check_size(size)?;
            next.size = size;
        }
        if let Some(view) = u.view {
            next.view = view;
        }
        if let Some(render) = u.render {
            if !render.background.iter().all(|c| c.is_finite() && (0.0..=1.0).contains(c)) {
                return Err("render.background: components must be in [0, 1]".into());
            }
            check_lighting(&render.lighting)?;
            next.render = render;
        }
        if let Some(clipping) = u.clipping {
            next.clipping = clipping;
        }
        if let Some(q) = u.jpeg_quality {
            if !(1..=100).contains(&q) {
                return Err(format!("jpeg_quality must be in 1..=100, got {q}"));
            }
            next.jpeg_quality = q;
        }
        if let Some(d) = next.render.sample_distance {
            let s = info.min_spacing();
            let (lo, hi) = (SAMPLE_DISTANCE_RANGE.0 * s, SAMPLE_DISTANCE_RANGE.1 * s);
            if !(d.is_finite() && (lo..=hi).contains(&d)) {
                return Err(format!(
                    "render.sample_distance {d} mm is outside [{lo}, {hi}] mm (1/16 to 16 times the smallest spacing)"
                ));
            }
        }
        if let Some(lu) = u.labels {
            let Some(labels) = &next.labels else {
                return Err("labels: this volume has no label map (start brickcast view with --labels FILE)".into());
            };
            next.labels = Some(labels.apply(lu)?);
        }
        next.settings(next.size).validate(info).map_err(|e| e.to_string())?;
        // Built last, so that a rejected update never bumps the revision.
        if let Some(tf) = u.tf {
            next.tf = std::sync::Arc::new(build_tf(&tf)?);
        }
        next.seq = u.seq;
        next.interactive = u.interactive;
        Ok(next)
    }
}

pub fn check_size(size: [usize; 2]) -> Result<(), String> {
    if size.iter().any(|&n| n == 0 || n > MAX_EDGE) {
        return Err(format!("size {}x{} is invalid: each side must be 1..={MAX_EDGE}", size[0], size[1]));
    }
    Ok(())
}

/// Parses one text message.
pub fn parse(text: &str) -> Result<ClientMessage, String> {
    if text.len() > MAX_MESSAGE_BYTES {
        return Err(format!("message of {} bytes is over the limit of {MAX_MESSAGE_BYTES}", text.len()));
    }
    serde_json::from_str(text).map_err(|e| format!("bad message: {e}"))
}

/// What a frame (or still) is; sent before the image in each binary message.
#[derive(Clone, Debug, Serialize)]
pub struct FrameHeader {
    /// "frame" or "still".
    #[serde(rename = "type")]
    pub kind: &'static str,
    /// `seq` of the update (or still request) this image shows.
    pub seq: u64,
    /// Frames sent to this tab so far, this one included.
    pub frame: u64,
    /// Size of the image sent.
    pub width: usize,
    pub height: usize,
    /// Size the tab asked for (the image is smaller while interactive).
    pub full_width: usize,
    pub full_height: usize,
    pub interactive: bool,
    /// Image edge scale and sample-distance multiplier of this frame.
    pub scale: f64,
    pub step: f64,
    pub sample_distance: f64,
    pub render_ms: f64,
    pub encode_ms: f64,
    /// Frames per second delivered to this tab over the last 1.5 s; 0 when
    /// this is the only frame in that time.
    pub fps: f64,
    pub mime: &'static str,
}

impl FrameHeader {
    /// `[u32 LE header length][header JSON][image]`.
    pub fn pack(&self, image: &[u8]) -> Vec<u8> {
        let header = serde_json::to_vec(self).expect("plain fields serialize");
        let mut out = Vec::with_capacity(4 + header.len() + image.len());
        out.extend_from_slice(&(header.len() as u32).to_le_bytes());
        out.extend_from_slice(&header);
        out.extend_from_slice(image);
        out
    }
}

/// A text error for one client.
pub fn error_message(seq: Option<u64>, message: &str) -> String {
    serde_json::json!({"type": "error", "seq": seq, "message": message}).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use brickcast_core::phantom::phantom;

    fn state_and_info() -> (TabState, VolumeInfo) {
        let v = phantom([16, 16, 16]).unwrap();
        let tf = brickcast_core::transfer::presets::preset("bone", v.value_range()).unwrap();
        (TabState::new(std::sync::Arc::new(tf), 85), VolumeInfo::of(&v))
    }

    fn update(json: &str) -> Result<TabState, String> {
        let (s, info) = state_and_info();
        match parse(json)? {
            ClientMessage::Update(u) => s.apply(*u, &info),
            _ => Err("not an update".into()),
        }
    }

    /// A state with labels 1, 2 and 5 (fused), and `json` applied to it.
    fn labelled(json: &str) -> Result<TabState, String> {
        let (s, info) = state_and_info();
        let s = s.with_labels(Some(TabLabels::new(LabelTable::with_palette([1, 2, 5]), LabelMode::Fused)));
        match parse(json)? {
            ClientMessage::Update(u) => s.apply(*u, &info),
            _ => Err("not an update".into()),
        }
    }

    #[test]
    fn label_edits_apply_per_label_and_solo_hides_the_others() {
        let s = labelled(
            r#"{"type":"update","labels":{"mode":"alone","edits":[{"value":2,"visible":false},{"value":5,"opacity":0.25,"color":[1,0,0]}]}}"#,
        )
        .unwrap();
        let l = s.labels.as_ref().unwrap();
        assert_eq!(l.mode, LabelMode::Alone);
        assert!(!l.table.get(2).unwrap().visible && l.table.get(1).unwrap().visible);
        let five = l.table.get(5).unwrap();
        assert_eq!((five.opacity, five.color), (0.25, [1.0, 0.0, 0.0]));
        assert!(Arc::ptr_eq(&l.drawn(), &l.table), "no solo: the table itself");
        // Solo 2: only 2 drawn, though hidden in the tab's table; 0 ends it.
        let solo = l
            .apply(LabelUpdate {
                solo: Some(2),
                ..Default::default()
            })
            .unwrap();
        let drawn = solo.drawn();
        let visible: Vec<u16> = drawn.iter().filter(|(_, l)| l.visible).map(|(v, _)| v).collect();
        assert_eq!(visible, [2]);
        assert!(!solo.table.get(2).unwrap().visible, "solo leaves the table as it was");
        let back = solo
            .apply(LabelUpdate {
                solo: Some(0),
                ..Default::default()
            })
            .unwrap();
        assert_eq!(back.solo, None);
        assert_eq!(back.drawn().iter().filter(|(_, l)| l.visible).count(), 2);
    }

    #[test]
    fn bad_label_edits_are_rejected_with_a_reason_and_change_nothing() {
        for (json, want) in [
            (
                r#"{"type":"update","labels":{"edits":[{"value":7,"visible":false}]}}"#,
                "labels.edits[0]: label 7 is not in the label map",
            ),
            (
                r#"{"type":"update","labels":{"edits":[{"value":0,"visible":true}]}}"#,
                "label 0 is the background",
            ),
            (
                r#"{"type":"update","labels":{"edits":[{"value":1},{"value":2,"opacity":1.5}]}}"#,
                "labels.edits[1]: label 2: opacity 1.5 is not in [0, 1]",
            ),
            (
                r#"{"type":"update","labels":{"edits":[{"value":2,"opacity":-0.1}]}}"#,
                "opacity -0.1",
            ),
            (
                r#"{"type":"update","labels":{"edits":[{"value":2,"opacity":1e39}]}}"#,
                "opacity inf",
            ),
            (
                r#"{"type":"update","labels":{"edits":[{"value":2,"color":[1,2,0]}]}}"#,
                "labels.edits[0]: label 2: colour [1.0, 2.0, 0.0]",
            ),
            (r#"{"type":"update","labels":{"edits":[{"value":2,"color":[1,0]}]}}"#, "bad message"),
            (r#"{"type":"update","labels":{"edits":[{"value":70000}]}}"#, "bad message"),
            (
                r#"{"type":"update","labels":{"edits":[{"value":2,"colour":[1,0,0]}]}}"#,
                "unknown field",
            ),
            (
                r#"{"type":"update","labels":{"solo":9}}"#,
                "labels.solo: label 9 is not in the label map",
            ),
            (r#"{"type":"update","labels":{"mode":"xray"}}"#, "unknown variant"),
            (r#"{"type":"update","labels":{"bogus":1}}"#, "unknown field"),
        ] {
            let e = labelled(json).unwrap_err();
            assert!(e.contains(want), "{json}: {e}");
        }
        // Without a label map, any label section is refused.
        let e = update(r#"{"type":"update","labels":{"mode":"alone"}}"#).unwrap_err();
        assert!(e.contains("no label map"), "{e}");
        // A pick parses; a bad one does not.
        assert!(matches!(
            parse(r#"{"type":"pick","seq":4,"x":3,"y":9}"#),
            Ok(ClientMessage::Pick(PickRequest { seq: 4, x: 3, y: 9 }))
        ));
        for bad in [
            r#"{"type":"pick","x":-1,"y":0}"#,
            r#"{"type":"pick","x":1}"#,
            r#"{"type":"pick","x":1,"y":2,"z":3}"#,
        ] {
            assert!(parse(bad).unwrap_err().contains("bad message"), "{bad}");
        }
    }

    #[test]
    fn good_updates_apply() {
        let s = update(r#"{"type":"update","seq":3,"size":[300,200],"view":{"zoom":2},"render":{"blend":"mip"}}"#).unwrap();
        assert_eq!((s.size, s.view.zoom, s.render.blend, s.seq), ([300, 200], 2.0, BlendMode::Mip, 3));
        let s = update(r#"{"type":"update","tf":{"colors":[[0,1,1,1]],"opacities":[[0,0],[100,1]]}}"#).unwrap();
        assert_eq!(s.tf.opacities().len(), 2);
    }

    #[test]
    fn lighting_overrides_the_tfs_material_field_by_field() {
        let tf = r#""tf":{"colors":[[0,1,1,1]],"opacities":[[0,0],[100,1]],"shading":false,
            "lighting":{"ambient":0.1,"diffuse":0.6,"specular":0.5,"specular_power":40}}"#;
        // Without render.lighting: the function's material.
        let s = update(&format!(r#"{{"type":"update",{tf}}}"#)).unwrap();
        let l = s.settings(s.size).lighting;
        assert_eq!((l.ambient, l.specular_power), (0.1, 40.0));
        let json = format!(r#"{{"type":"update",{tf},"render":{{"shading":true,"lighting":{{"ambient":0.9,"specular_power":128}}}}}}"#);
        let s = update(&json).unwrap();
        let r = s.settings(s.size);
        assert!(r.shading, "the tab's shading wins over the function's");
        let l = r.lighting;
        assert_eq!((l.ambient, l.diffuse, l.specular, l.specular_power), (0.9, 0.6, 0.5, 128.0));
        let s = update(r#"{"type":"update","render":{"lighting":{"ambient":0,"diffuse":1,"specular":0,"specular_power":1}}}"#).unwrap();
        assert_eq!(s.settings(s.size).lighting.diffuse, 1.0);
    }

    #[test]
    fn bad_updates_are_rejected_with_a_reason() {
        for (json, want) in [
            (r#"{"type":"update","bogus":1}"#, "unknown field"),
            (r#"{"type":"update","view":{"zoom":2,"bogus":1}}"#, "unknown field"),
            (r#"{"type":"render"}"#, "unknown variant"),
            (r#"{"type":"update","size":[5000,10]}"#, "size"),
            (r#"{"type":"update","size":[0,10]}"#, "size"),
            (r#"{"type":"update","view":{"zoom":NaN}}"#, "bad message"),
            (r#"{"type":"update","view":{"zoom":1e400}}"#, ""),
            (r#"{"type":"update","view":{"zoom":-1}}"#, "zoom"),
            (r#"{"type":"update","render":{"sample_distance":1e-9}}"#, "sample_distance"),
            (r#"{"type":"update","render":{"sample_distance":1e9}}"#, "sample_distance"),
            (r#"{"type":"update","render":{"background":[2,0,0]}}"#, "background"),
            (r#"{"type":"update","jpeg_quality":0}"#, "jpeg_quality"),
            (
                r#"{"type":"update","render":{"lighting":{"ambient":-0.1}}}"#,
                "render.lighting.ambient",
            ),
            (
                r#"{"type":"update","render":{"lighting":{"diffuse":1.5}}}"#,
                "render.lighting.diffuse",
            ),
            (
                r#"{"type":"update","render":{"lighting":{"specular":2}}}"#,
                "render.lighting.specular",
            ),
            (
                r#"{"type":"update","render":{"lighting":{"specular_power":129}}}"#,
                "specular_power 129",
            ),
            (
                r#"{"type":"update","render":{"lighting":{"specular_power":1e39}}}"#,
                "specular_power",
            ),
            (r#"{"type":"update","render":{"lighting":{"shininess":3}}}"#, "unknown field"),
            (r#"{"type":"update","clipping":{"crop":[[1,1,1],[0,0,0]]}}"#, "crop"),
            (
                r#"{"type":"update","tf":{"colors":[[0,1,1,1]],"opacities":[[5,1],[1,1]]}}"#,
                "sorted",
            ),
            (r#"not json"#, "bad message"),
        ] {
            let e = update(json).unwrap_err();
            assert!(e.contains(want), "{json}: {e}");
        }
        let big = format!(r#"{{"type":"update","seq":1{}}}"#, " ".repeat(MAX_MESSAGE_BYTES));
        assert!(update(&big).unwrap_err().contains("over the limit"));
    }

    #[test]
    fn header_packs_length_first() {
        let h = FrameHeader {
            kind: "frame",
            seq: 1,
            frame: 1,
            width: 2,
            height: 2,
            full_width: 2,
            full_height: 2,
            interactive: false,
            scale: 1.0,
            step: 1.0,
            sample_distance: 0.5,
            render_ms: 1.0,
            encode_ms: 1.0,
            fps: 0.0,
            mime: "image/jpeg",
        };
        let p = h.pack(&[9, 9]);
        let n = u32::from_le_bytes(p[..4].try_into().unwrap()) as usize;
        let v: serde_json::Value = serde_json::from_slice(&p[4..4 + n]).unwrap();
        assert_eq!(v["type"], "frame");
        assert_eq!(&p[4 + n..], &[9, 9]);
    }
}
