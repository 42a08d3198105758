//! Label names, colours, opacities and visibility, and the
//! `--label-colors` JSON that edits them.

use std::collections::BTreeMap;

use super::LabelError;

/// How one label is drawn.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Label {
    pub name: String,
    /// Linear RGB in [0, 1].
    pub color: [f32; 3],
    /// Opacity of the label's surface, in [0, 1].
    pub opacity: f32,
    pub visible: bool,
}

/// The labels of a map, by label value (0, background, is never in it).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct LabelTable {
    labels: BTreeMap<u16, Label>,
}

/// A stable colour for label `v` when the file gives none: hues a golden
/// angle apart, so neighbouring values differ and a value keeps its colour
/// whatever other labels the file holds.
pub fn palette(v: u16) -> [f32; 3] {
    let h = (v as f64 * 0.618_033_988_749_895).fract() * 6.0;
    let (s, val) = (0.65, 0.9);
    let c = val * s;
    let x = c * (1.0 - (h % 2.0 - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = val - c;
    [(r + m) as f32, (g + m) as f32, (b + m) as f32]
}

impl LabelTable {
    /// Every value in `values` (0 skipped) as "label N", palette colour, opaque, visible.
    pub fn with_palette(values: impl IntoIterator<Item = u16>) -> Self {
        let labels = values
            .into_iter()
            .filter(|&v| v != 0)
            .map(|v| {
                (
                    v,
                    Label {
                        name: format!("label {v}"),
                        color: palette(v),
                        opacity: 1.0,
                        visible: true,
                    },
                )
            })
            .collect();
        LabelTable { labels }
    }
    /// Sets label `v` (value 0 is refused).
    pub fn insert(&mut self, v: u16, label: Label) -> Result<(), LabelError> {
        if v == 0 {
            return Err(LabelError::BadTable("label 0 is the background and cannot be drawn".into()));
        }
        check_label(v, &label)?;
        self.labels.insert(v, label);
        Ok(())
    }
    pub fn get(&self, v: u16) -> Option<&Label> {
        self.labels.get(&v)
    }
    pub fn iter(&self) -> impl Iterator<Item = (u16, &Label)> {
        self.labels.iter().map(|(&v, l)| (v, l))
    }
    pub fn len(&self) -> usize {
        self.labels.len()
    }
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// Applies `--label-colors` overrides:
    /// `{"<label value or name>": {"name": …, "color": [r, g, b], "opacity": a, "visible": bool}, …}`,
    /// every field optional; `"*"` applies to every label first, then the
    /// named ones. Colours are in [0, 1], or 0–255 when a component exceeds 1.
    /// A key that matches no label, an unknown field or a value out of range
    /// is an error naming it.
    pub fn apply_json(&mut self, json: &str) -> Result<(), LabelError> {
        #[derive(serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Edit {
            name: Option<String>,
            color: Option<[f64; 3]>,
            opacity: Option<f32>,
            visible: Option<bool>,
        }
        let bad = |m: String| LabelError::BadTable(m);
        let edits: BTreeMap<String, Edit> =
            serde_json::from_str(json).map_err(|e| bad(format!("not a JSON object of label edits: {e}")))?;
        let mut ordered: Vec<(&String, &Edit)> = edits.iter().filter(|(k, _)| *k == "*").collect();
        ordered.extend(edits.iter().filter(|(k, _)| *k != "*"));
        for (key, edit) in ordered {
            let targets: Vec<u16> = if key == "*" {
                self.labels.keys().copied().collect()
            } else if let Ok(v) = key.trim().parse::<u16>() {
                if !self.labels.contains_key(&v) {
                    return Err(bad(format!("label {v} is not in the label map (its labels: {})", self.summary())));
                }
                vec![v]
            } else {
                let found: Vec<u16> = self
                    .labels
                    .iter()
                    .filter(|(_, l)| l.name.eq_ignore_ascii_case(key.trim()))
                    .map(|(&v, _)| v)
                    .collect();
                if found.is_empty() {
                    return Err(bad(format!("no label is named '{key}' (its labels: {})", self.summary())));
                }
                found
            };
            for v in targets {
                let mut l = self.labels[&v].clone();
                if let Some(n) = &edit.name {
                    l.name = n.clone();
                }
                if let Some(c) = edit.color {
                    let scale = if c.iter().any(|&x| x > 1.0) { 255.0 } else { 1.0 };
                    l.color = c.map(|x| (x / scale) as f32);
                }
                if let Some(a) = edit.opacity {
                    l.opacity = a;
                }
                if let Some(vis) = edit.visible {
                    l.visible = vis;
                }
                check_label(v, &l).map_err(|e| bad(format!("'{key}': {e}")))?;
                self.labels.insert(v, l);
            }
        }
        Ok(())
    }

    fn summary(&self) -> String {
        let mut s: Vec<String> = self.labels.iter().take(8).map(|(v, l)| format!("{v} '{}'", l.name)).collect();
        if self.labels.len() > 8 {
            s.push(format!("… {} in all", self.labels.len()));
        }
        if s.is_empty() {
            "none".into()
        } else {
            s.join(", ")
        }
    }

    /// The style of every value for the march: `(rgb, opacity)` of visible
    /// labels with opacity > 0, `None` for the rest (a dense table indexed by
    /// label value, up to the largest label).
    pub(crate) fn styles(&self) -> Vec<Option<([f32; 3], f32)>> {
        let n = self.labels.keys().next_back().map_or(1, |&v| v as usize + 1);
        let mut out = vec![None; n];
        for (&v, l) in &self.labels {
            if l.visible && l.opacity > 0.0 {
                out[v as usize] = Some((l.color, l.opacity));
            }
        }
        out
    }
}

fn check_label(v: u16, l: &Label) -> Result<(), LabelError> {
    if !l.color.iter().all(|c| c.is_finite() && (0.0..=1.0).contains(c)) {
        return Err(LabelError::BadTable(format!(
            "label {v}: colour {:?} is not three components in [0, 1] (or 0-255)",
            l.color
        )));
    }
    if !(l.opacity.is_finite() && (0.0..=1.0).contains(&l.opacity)) {
        return Err(LabelError::BadTable(format!("label {v}: opacity {} is not in [0, 1]", l.opacity)));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn palette_is_stable_and_in_range() {
        for v in 1..300u16 {
            let c = palette(v);
            assert!(c.iter().all(|x| (0.0..=1.0).contains(x)), "{v}: {c:?}");
            assert_ne!(palette(v), palette(v + 1));
        }
    }

    #[test]
    fn json_edits_by_value_name_and_star() {
        let mut t = LabelTable::with_palette([1, 2, 3]);
        t.apply_json(r#"{"*": {"opacity": 0.5}, "2": {"name": "liver", "color": [255, 0, 0]}, "label 3": {"visible": false}}"#)
            .unwrap();
        assert_eq!(t.get(1).unwrap().opacity, 0.5);
        let l2 = t.get(2).unwrap();
        assert_eq!((l2.name.as_str(), l2.color, l2.opacity), ("liver", [1.0, 0.0, 0.0], 0.5));
        assert!(!t.get(3).unwrap().visible);
        let s = t.styles();
        assert!(s[3].is_none() && s[2].is_some() && s[0].is_none());
    }

    #[test]
    fn bad_json_edits_are_clear_errors() {
        let t = LabelTable::with_palette([1, 2]);
        for (json, want) in [
            (r#"{"7": {}}"#, "label 7 is not in the label map"),
            (r#"{"kidney": {}}"#, "no label is named 'kidney'"),
            (r#"{"1": {"opacity": 2}}"#, "opacity 2 is not in [0, 1]"),
            (r#"{"1": {"color": [1, -1, 0]}}"#, "colour"),
            (r#"{"1": {"colour": [1, 0, 0]}}"#, "unknown field"),
            ("[1, 2]", "not a JSON object"),
        ] {
            let e = t.clone().apply_json(json).unwrap_err().to_string();
            assert!(e.contains(want), "{json}: {e}");
        }
        assert!(LabelTable::default().insert(0, t.get(1).unwrap().clone()).is_err());
    }
}
