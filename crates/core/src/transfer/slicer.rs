//! 3D Slicer's volume properties: its built-in presets (`presets.xml`, all
//! 25, with Slicer's names) and the files its users have — a scene or
//! preset file of `<VolumeProperty>` elements (MRML XML), the legacy `.vp`
//! text file and the `.vp.json` document (schema
//! `volume-property-schema-v1.0.0.json`).
//!
//! A Slicer volume property is VTK's `vtkVolumeProperty`: colour and
//! scalar opacity over the scalar value, a gradient opacity over the
//! gradient magnitude, a shade flag, ambient / diffuse / specular /
//! specular power, and an interpolation type. All of it maps onto a
//! [`TransferFunction`] with a [`Material`] and a gradient opacity; the
//! scalar-opacity unit distance is VTK's default, 1 mm, unless a
//! `.vp.json` gives `scalarOpacityUnitDistance`.
//!
//! Values are taken as they are: Slicer's opacities and colours lie in
//! [0, 1] like brickcast's, and anything outside is refused, not clamped.
//! Departures, each stated where it happens: `.vp.json` points with VTK's midpoint/sharpness shaping (other
//! than the linear midpoint 0.5, sharpness 0) are resampled into
//! [`SHAPED_SEGMENT_POINTS`] linear pieces per segment with VTK's
//! `vtkPiecewiseFunction` curve; interpolation `nearest` is recorded in
//! [`SlicerPreset::interpolation`] but not applied: the transfer function
//! carries no interpolation, so a frame samples as its settings say
//! (trilinear unless `--interpolation nearest`). Values a
//! file gives are validated like any transfer function's, and counts are
//! checked against the numbers actually present before anything is kept.

use std::sync::OnceLock;

use super::{Material, TransferError, TransferFunction};
use crate::shading::Lighting;

/// Slicer's `presets.xml`, shipped in the crate.
const PRESETS_XML: &str = include_str!("../../presets/slicer-presets.xml");

/// Linear pieces a shaped (midpoint/sharpness) `.vp.json` segment becomes.
pub const SHAPED_SEGMENT_POINTS: usize = 16;

/// Most numbers accepted in one function of a volume property.
const MAX_VALUES: usize = 1 << 18;

/// One Slicer volume property.
#[derive(Clone, Debug)]
pub struct SlicerPreset {
    pub name: String,
    pub tf: TransferFunction,
    /// Slicer's interpolation type: `"nearest"`, `"linear"` or `"cubic"`.
    pub interpolation: &'static str,
}

fn bad(problem: impl Into<String>) -> TransferError {
    TransferError::Slicer(problem.into())
}

/// Slicer's 25 built-in presets, in `presets.xml` order.
pub fn builtin() -> &'static [SlicerPreset] {
    static PRESETS: OnceLock<Vec<SlicerPreset>> = OnceLock::new();
    PRESETS.get_or_init(|| parse_mrml(PRESETS_XML).expect("the shipped presets.xml is valid (tested)"))
}

/// The built-in Slicer preset `name`, matched case-insensitively.
pub fn find(name: &str) -> Option<&'static SlicerPreset> {
    builtin().iter().find(|p| p.name.eq_ignore_ascii_case(name))
}

/// Every `<VolumeProperty>` element of an MRML document (Slicer's
/// `presets.xml`, a user's own preset file, a saved scene).
pub fn parse_mrml(text: &str) -> Result<Vec<SlicerPreset>, TransferError> {
    let doc = roxmltree::Document::parse(text).map_err(|e| bad(format!("not XML: {e}")))?;
    let mut out = Vec::new();
    for node in doc.descendants().filter(|n| n.has_tag_name("VolumeProperty")) {
        let name = node.attribute("name").unwrap_or("unnamed").to_string();
        let attr = |a: &str| node.attribute(a).ok_or_else(|| bad(format!("{name}: no {a} attribute")));
        let number = |a: &str| -> Result<f32, TransferError> {
            let s = attr(a)?;
            s.trim()
                .parse::<f32>()
                .map_err(|_| bad(format!("{name}: {a}=\"{s}\" is not a number")))
        };
        let fields = VpFields {
            interpolation: attr("interpolation")?,
            shade: attr("shade")?,
            lighting: Lighting {
                ambient: number("ambient")?,
                diffuse: number("diffuse")?,
                specular: number("specular")?,
                specular_power: number("specularPower")?,
            },
            scalar_opacity: attr("scalarOpacity")?,
            gradient_opacity: attr("gradientOpacity")?,
            color: attr("colorTransfer")?,
        };
        out.push(fields.build(name)?);
    }
    if out.is_empty() {
        return Err(bad("no <VolumeProperty> element"));
    }
    Ok(out)
}

/// A legacy `.vp` file: nine lines (interpolation, shade, diffuse,
/// ambient, specular, specular power, scalar opacity, gradient opacity,
/// colour), each function as `count values…`.
pub fn parse_vp(text: &str, name: &str) -> Result<SlicerPreset, TransferError> {
    let lines: Vec<&str> = text.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
    if lines.len() != 9 {
        return Err(bad(format!("a .vp file has 9 non-empty lines, this one {}", lines.len())));
    }
    let number = |i: usize, what: &str| -> Result<f32, TransferError> {
        lines[i]
            .parse::<f32>()
            .map_err(|_| bad(format!("line {}: {what} \"{}\" is not a number", i + 1, lines[i])))
    };
    let fields = VpFields {
        interpolation: lines[0],
        shade: lines[1],
        lighting: Lighting {
            diffuse: number(2, "diffuse")?,
            ambient: number(3, "ambient")?,
            specular: number(4, "specular")?,
            specular_power: number(5, "specular power")?,
        },
        scalar_opacity: lines[6],
        gradient_opacity: lines[7],
        color: lines[8],
    };
    fields.build(name.to_string())
}

/// The parts of a `VolumeProperty` in Slicer's text encoding.
struct VpFields<'a> {
    interpolation: &'a str,
    shade: &'a str,
    lighting: Lighting,
    scalar_opacity: &'a str,
    gradient_opacity: &'a str,
    color: &'a str,
}

impl VpFields<'_> {
    fn build(&self, name: String) -> Result<SlicerPreset, TransferError> {
        // Name the property once, whether the error is ours or the transfer function's.
        let at = |e: TransferError| match e {
            TransferError::Slicer(why) => bad(format!("{name}: {why}")),
            other => bad(format!("{name}: {other}")),
        };
        let interpolation = match self.interpolation.trim() {
            "0" => "nearest",
            "1" => "linear",
            "2" => "cubic",
            other => return Err(bad(format!("{name}: interpolation \"{other}\" is not 0, 1 or 2"))),
        };
        let shading = match self.shade.trim() {
            "0" => false,
            "1" => true,
            other => return Err(bad(format!("{name}: shade \"{other}\" is not 0 or 1"))),
        };
        let pairs = |s: &str, what: &str| -> Result<Vec<(f64, f32)>, TransferError> {
            Ok(tuples(s, 2, what).map_err(at)?.iter().map(|t| (t[0], t[1] as f32)).collect())
        };
        let colors = tuples(self.color, 4, "colorTransfer")
            .map_err(at)?
            .iter()
            .map(|t| (t[0], [t[1] as f32, t[2] as f32, t[3] as f32]))
            .collect();
        let tf = TransferFunction::new(colors, pairs(self.scalar_opacity, "scalarOpacity")?, 1.0)
            .and_then(|t| t.with_gradient_opacity(pairs(self.gradient_opacity, "gradientOpacity")?))
            .and_then(|t| {
                t.with_material(Material {
                    shading: Some(shading),
                    lighting: Some(self.lighting),
                })
            })
            .map_err(at)?;
        Ok(SlicerPreset { name, tf, interpolation })
    }
}

/// `"count v0 v1 …"` as tuples of `k` numbers: the count must equal the
/// numbers that follow and be a multiple of `k`.
fn tuples(s: &str, k: usize, what: &str) -> Result<Vec<Vec<f64>>, TransferError> {
    let mut it = s.split_ascii_whitespace();
    let count: usize = it
        .next()
        .and_then(|c| c.parse().ok())
        .ok_or_else(|| bad(format!("{what} does not start with a count")))?;
    if count == 0 || !count.is_multiple_of(k) || count > MAX_VALUES {
        return Err(bad(format!(
            "{what}: count {count} is not a positive multiple of {k} (at most {MAX_VALUES})"
        )));
    }
    let values: Vec<f64> = it
        .map(|v| v.parse::<f64>().map_err(|_| bad(format!("{what}: \"{v}\" is not a number"))))
        .collect::<Result<_, _>>()?;
    if values.len() != count {
        return Err(bad(format!("{what}: count says {count} numbers, {} follow", values.len())));
    }
    Ok(values.chunks(k).map(<[f64]>::to_vec).collect())
}

/// A transfer function from a file's text, whatever of brickcast's and
/// Slicer's formats it is in: brickcast's JSON, a `.vp.json` document, a
/// `.vp` text file (by `file_name`'s extension), or an MRML document of
/// `<VolumeProperty>` elements, of which `pick` names one (any case; may be
/// left out when there is only one). `pick` is refused for the formats
/// that hold a single function, so a typo is not silently ignored.
pub fn parse_any(text: &str, file_name: &str, pick: Option<&str>) -> Result<TransferFunction, TransferError> {
    let lower = file_name.to_ascii_lowercase();
    let trimmed = text.trim_start();
    if trimmed.starts_with('<') {
        let all = parse_mrml(text)?;
        let names = || all.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(", ");
        return match (pick, all.len()) {
            (None, 1) => Ok(all[0].tf.clone()),
            (None, n) => Err(bad(format!(
                "the file holds {n} volume properties ({}): pick one by name (on the command line: --preset NAME)",
                names()
            ))),
            (Some(name), _) => all
                .iter()
                .find(|p| p.name.eq_ignore_ascii_case(name))
                .map(|p| p.tf.clone())
                .ok_or_else(|| bad(format!("no volume property '{name}' in the file (it has {})", names()))),
        };
    }
    if let Some(name) = pick {
        return Err(bad(format!(
            "--preset {name} picks a volume property from an MRML file; this file holds one transfer function"
        )));
    }
    if lower.ends_with(".vp") {
        return parse_vp(text, file_name).map(|p| p.tf);
    }
    TransferFunction::from_json(text)
}

/// Whether `text` is a Slicer `.vp.json` document rather than brickcast's
/// own transfer-function JSON.
pub fn looks_like_vp_json(text: &str) -> bool {
    text.contains("\"volumeProperties\"")
}

mod json {
    //! The `.vp.json` document, as far as brickcast reads it.
    #[derive(serde::Deserialize, serde::Serialize)]
    pub struct Doc {
        #[serde(rename = "@schema")]
        pub schema: String,
        #[serde(rename = "volumeProperties")]
        pub volume_properties: Vec<Property>,
    }
    #[derive(serde::Deserialize, serde::Serialize)]
    #[serde(rename_all = "camelCase")]
    pub struct Property {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pub name: Option<String>,
        #[serde(default = "linear")]
        pub interpolation_type: String,
        pub components: Vec<Component>,
    }
    fn linear() -> String {
        "linear".into()
    }
    #[derive(serde::Deserialize, serde::Serialize)]
    #[serde(rename_all = "camelCase")]
    pub struct Component {
        #[serde(default)]
        pub shade: bool,
        pub lighting: Option<Lighting>,
        #[serde(default)]
        pub disable_gradient_opacity: bool,
        #[serde(default = "one")]
        pub scalar_opacity_unit_distance: f64,
        pub scalar_opacity: Function<Point>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pub gradient_opacity: Option<Function<Point>>,
        pub rgb_transfer_function: Function<ColorPoint>,
    }
    fn one() -> f64 {
        1.0
    }
    #[derive(serde::Deserialize, serde::Serialize, Clone, Copy)]
    #[serde(rename_all = "camelCase")]
    pub struct Lighting {
        pub ambient: f32,
        pub diffuse: f32,
        pub specular: f32,
        pub specular_power: f32,
    }
    #[derive(serde::Deserialize, serde::Serialize)]
    pub struct Function<P> {
        pub points: Vec<P>,
    }
    #[derive(serde::Deserialize, serde::Serialize, Clone, Copy)]
    pub struct Point {
        pub x: f64,
        pub y: f64,
        #[serde(default = "half")]
        pub midpoint: f64,
        #[serde(default)]
        pub sharpness: f64,
    }
    #[derive(serde::Deserialize, serde::Serialize, Clone, Copy)]
    pub struct ColorPoint {
        pub x: f64,
        pub color: [f64; 3],
        #[serde(default = "half")]
        pub midpoint: f64,
        #[serde(default)]
        pub sharpness: f64,
    }
    fn half() -> f64 {
        0.5
    }
}

/// The URL Slicer writes as `@schema`.
pub const VP_JSON_SCHEMA: &str =
    "https://raw.githubusercontent.com/slicer/slicer/main/Modules/Loadable/VolumeRendering/Resources/Schema/volume-property-schema-v1.0.0.json#";

/// The first volume property of a `.vp.json` document (its first
/// component: brickcast renders one scalar).
pub fn parse_json(text: &str) -> Result<SlicerPreset, TransferError> {
    let doc: json::Doc = serde_json::from_str(text).map_err(|e| bad(format!("invalid .vp.json: {e}")))?;
    if !doc.schema.contains("volume-property-schema-v1.") {
        return Err(bad(format!(
            "unsupported .vp.json schema '{}' (expected volume-property-schema-v1.x)",
            doc.schema
        )));
    }
    let p = doc
        .volume_properties
        .first()
        .ok_or_else(|| bad(".vp.json: volumeProperties is empty"))?;
    let c = p
        .components
        .first()
        .ok_or_else(|| bad(".vp.json: the volume property has no components"))?;
    let interpolation = match p.interpolation_type.as_str() {
        "nearest" => "nearest",
        "linear" => "linear",
        "cubic" => "cubic",
        other => {
            return Err(bad(format!(
                ".vp.json: interpolationType '{other}' is not nearest, linear or cubic"
            )))
        }
    };
    let scalar = |f: &json::Function<json::Point>| shaped(f.points.iter().map(|p| (p.x, [p.y], p.midpoint, p.sharpness)));
    let colors = shaped(
        c.rgb_transfer_function
            .points
            .iter()
            .map(|p| (p.x, p.color, p.midpoint, p.sharpness)),
    )?;
    let opacities = scalar(&c.scalar_opacity)?;
    let gradient = match (&c.gradient_opacity, c.disable_gradient_opacity) {
        (Some(g), false) => scalar(g)?,
        _ => Vec::new(),
    };
    let tf = TransferFunction::new(
        colors.iter().map(|(x, y)| (*x, y.map(|v| v as f32))).collect(),
        opacities.iter().map(|(x, y)| (*x, y[0] as f32)).collect(),
        c.scalar_opacity_unit_distance,
    )
    .and_then(|t| t.with_gradient_opacity(gradient.iter().map(|(x, y)| (*x, y[0] as f32)).collect()))
    .and_then(|t| {
        t.with_material(Material {
            shading: Some(c.shade),
            lighting: c.lighting.map(|l| Lighting {
                ambient: l.ambient,
                diffuse: l.diffuse,
                specular: l.specular,
                specular_power: l.specular_power,
            }),
        })
    })?;
    Ok(SlicerPreset {
        name: p.name.clone().unwrap_or_else(|| "vp.json".into()),
        tf,
        interpolation,
    })
}

/// `tf` as a Slicer `.vp.json` document (linear points, one component),
/// which Slicer's Volume Rendering module loads.
pub fn to_json(tf: &TransferFunction, name: &str) -> String {
    let point = |&(x, y): &(f64, f32)| json::Point {
        x,
        y: y as f64,
        midpoint: 0.5,
        sharpness: 0.0,
    };
    let (shading, lighting) = tf.material().resolve(None, &Default::default());
    let doc = json::Doc {
        schema: VP_JSON_SCHEMA.into(),
        volume_properties: vec![json::Property {
            name: Some(name.into()),
            interpolation_type: "linear".into(),
            components: vec![json::Component {
                shade: shading,
                lighting: Some(json::Lighting {
                    ambient: lighting.ambient,
                    diffuse: lighting.diffuse,
                    specular: lighting.specular,
                    specular_power: lighting.specular_power,
                }),
                disable_gradient_opacity: tf.gradient_opacities().is_empty(),
                scalar_opacity_unit_distance: tf.unit_distance(),
                scalar_opacity: json::Function {
                    points: tf.opacities().iter().map(point).collect(),
                },
                gradient_opacity: (!tf.gradient_opacities().is_empty()).then(|| json::Function {
                    points: tf.gradient_opacities().iter().map(point).collect(),
                }),
                rgb_transfer_function: json::Function {
                    points: tf
                        .colors()
                        .iter()
                        .map(|(x, c)| json::ColorPoint {
                            x: *x,
                            color: c.map(|v| v as f64),
                            midpoint: 0.5,
                            sharpness: 0.0,
                        })
                        .collect(),
                },
            }],
        }],
    };
    serde_json::to_string_pretty(&doc).expect("plain numbers serialize")
}

/// Points `(x, y, midpoint, sharpness)` as linear points: a segment whose
/// shaping is not linear (midpoint 0.5 and sharpness 0) is resampled with
/// VTK's curve ([`vtk_shape`]) into [`SHAPED_SEGMENT_POINTS`] pieces.
fn shaped<const K: usize>(points: impl Iterator<Item = (f64, [f64; K], f64, f64)>) -> Result<Vec<(f64, [f64; K])>, TransferError> {
    let pts: Vec<_> = points.take(MAX_VALUES + 1).collect();
    if pts.len() > MAX_VALUES {
        return Err(bad(format!(".vp.json: more than {MAX_VALUES} points")));
    }
    let mut out = Vec::with_capacity(pts.len());
    for (i, &(x, y, mid, sharp)) in pts.iter().enumerate() {
        if !(0.0..=1.0).contains(&mid) || !(0.0..=1.0).contains(&sharp) {
            return Err(bad(format!(
                ".vp.json: point {i}: midpoint {mid} / sharpness {sharp} outside [0, 1]"
            )));
        }
        out.push((x, y));
        let Some(&(x1, y1, _, _)) = pts.get(i + 1) else { break };
        if (mid == 0.5 && sharp == 0.0) || x1 <= x {
            continue;
        }
        for s in 1..SHAPED_SEGMENT_POINTS {
            let t = s as f64 / SHAPED_SEGMENT_POINTS as f64;
            out.push((x + t * (x1 - x), std::array::from_fn(|k| vtk_shape(t, y[k], y1[k], mid, sharp))));
        }
    }
    Ok(out)
}

/// `vtkPiecewiseFunction`'s value at fraction `t` of a segment from `y0`
/// to `y1` with `midpoint` and `sharpness` (0: linear, 1: a step at the
/// midpoint, between: a Hermite curve flattened at the ends).
fn vtk_shape(t: f64, y0: f64, y1: f64, midpoint: f64, sharpness: f64) -> f64 {
    let m = midpoint.clamp(1e-5, 1.0 - 1e-5);
    let mut x = if t < m { 0.5 * t / m } else { 0.5 + 0.5 * (t - m) / (1.0 - m) };
    if sharpness > 0.99 {
        return if x < 0.5 { y0 } else { y1 };
    }
    if sharpness < 0.01 {
        return (1.0 - x) * y0 + x * y1;
    }
    let e = 1.0 + 10.0 * sharpness;
    if x < 0.5 {
        x = 0.5 * (x * 2.0).powf(e);
    } else if x > 0.5 {
        x = 1.0 - 0.5 * ((1.0 - x) * 2.0).powf(e);
    }
    let (ss, sss) = (x * x, x * x * x);
    let h1 = 2.0 * sss - 3.0 * ss + 1.0;
    let h2 = -2.0 * sss + 3.0 * ss;
    let h3 = sss - 2.0 * ss + x;
    let h4 = sss - ss;
    let slope = (1.0 - sharpness) * (y1 - y0);
    let v = h1 * y0 + h2 * y1 + h3 * slope + h4 * slope;
    v.clamp(y0.min(y1), y0.max(y1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_25_slicer_presets_load_with_their_properties() {
        let p = builtin();
        assert_eq!(p.len(), 25);
        let bone = find("ct-bone").unwrap();
        assert_eq!(bone.name, "CT-Bone");
        assert_eq!(bone.tf.opacities()[2], (641.385, 0.715686));
        assert_eq!(bone.tf.colors().len(), 4);
        let m = bone.tf.material();
        assert_eq!(m.shading, Some(true));
        assert_eq!(m.lighting.unwrap().specular_power, 10.0);
        assert!(!bone.tf.has_gradient_opacity(), "0 1 255 1 is no gradient opacity");
        assert_eq!(find("CT-SOFT-TISSUE").unwrap().tf.material().shading, Some(false));
        assert!(find("CT-Nothing").is_none());
    }

    #[test]
    fn vp_text_and_vp_json_round_trip_a_preset() {
        let vp = "1\n1\n0.9\n0.1\n0.2\n10\n8 -3024 0 -16.4458 0 641.385 0.715686 3071 0.705882\n4 0 1 255 0.5\n16 -3024 0 0 0 -16.4458 0.729412 0.254902 0.301961 641.385 0.905882 0.815686 0.552941 3071 1 1 1\n";
        let p = parse_vp(vp, "mine").unwrap();
        assert_eq!(p.tf.gradient_opacities(), &[(0.0, 1.0), (255.0, 0.5)]);
        assert_eq!(p.tf.material().lighting.unwrap().ambient, 0.1);
        let back = parse_json(&to_json(&p.tf, "mine")).unwrap();
        assert_eq!(back.tf.opacities(), p.tf.opacities());
        assert_eq!(back.tf.colors(), p.tf.colors());
        assert_eq!(back.tf.gradient_opacities(), p.tf.gradient_opacities());
        assert_eq!(back.tf.material(), p.tf.material());
        assert_eq!(back.name, "mine");
        // And through TransferFunction::from_json, which recognises the document.
        assert_eq!(
            TransferFunction::from_json(&to_json(&p.tf, "x")).unwrap().opacities(),
            p.tf.opacities()
        );
    }

    #[test]
    fn lying_counts_and_bad_values_are_errors() {
        let ok = "1\n1\n0.9\n0.1\n0.2\n10\n4 0 0 100 1\n4 0 1 255 1\n8 0 0 0 0 100 1 1 1\n";
        assert!(parse_vp(ok, "x").is_ok());
        let twice = parse_vp(&ok.replace("4 0 0 100 1", "6 0 0 100 1"), "x").unwrap_err().to_string();
        assert_eq!(twice.matches("Slicer volume property").count(), 1, "{twice}");
        for (bad, why) in [
            (ok.replace("4 0 0 100 1", "6 0 0 100 1"), "count says 6"),
            (ok.replace("4 0 0 100 1", "3 0 0 100"), "multiple of 2"),
            (ok.replace("4 0 0 100 1", "4 0 0 100 x"), "not a number"),
            (ok.replace("4 0 0 100 1", "4 100 0 0 1"), "not sorted"),
            (ok.replace("8 0 0 0 0 100 1 1 1", "8 0 0 0 0 100 2 1 1"), "outside [0, 1]"),
            (ok.replace("\n1\n0.9", "\n7\n0.9"), "shade"),
            (ok.replace("4 0 1 255 1", "4 0 1 255 1 9"), "count says 4"),
            ("1\n1\n".to_string(), "9 non-empty lines"),
        ] {
            let e = parse_vp(&bad, "x").unwrap_err().to_string();
            assert!(e.contains(why), "{bad:?}: {e}");
        }
        assert!(parse_mrml("<MRML/>").unwrap_err().to_string().contains("no <VolumeProperty>"));
        assert!(parse_mrml("<MRML").is_err());
        assert!(parse_json(r#"{"@schema": "other", "volumeProperties": []}"#).is_err());
    }

    #[test]
    fn any_format_is_read_and_pick_is_checked() {
        let two = PRESETS_XML;
        assert!(parse_any(two, "presets.xml", None)
            .unwrap_err()
            .to_string()
            .contains("pick one by name"));
        let aaa = parse_any(two, "presets.xml", Some("ct-aaa")).unwrap();
        assert_eq!(aaa.opacities().len(), 6);
        assert!(parse_any(two, "presets.xml", Some("nope"))
            .unwrap_err()
            .to_string()
            .contains("CT-AAA2"));
        let own = super::super::presets::preset("bone", (0.0, 1.0)).unwrap();
        assert_eq!(parse_any(&own.to_json(), "x.json", None).unwrap().opacities(), own.opacities());
        assert!(parse_any(&own.to_json(), "x.json", Some("bone")).is_err());
        let vp = "1\n0\n0.9\n0.1\n0.2\n10\n4 0 0 100 1\n4 0 1 255 1\n8 0 0 0 0 100 1 1 1\n";
        assert_eq!(parse_any(vp, "mine.VP", None).unwrap().material().shading, Some(false));
    }

    #[test]
    fn vtk_shaping_is_linear_at_defaults_and_a_step_when_sharp() {
        for t in [0.0, 0.25, 0.5, 0.9] {
            assert!((vtk_shape(t, 0.0, 1.0, 0.5, 0.0) - t).abs() < 1e-12);
            let v = vtk_shape(t, 0.2, 0.8, 0.3, 0.5);
            assert!((0.2..=0.8).contains(&v));
        }
        assert_eq!(vtk_shape(0.4, 0.0, 1.0, 0.5, 1.0), 0.0);
        assert_eq!(vtk_shape(0.6, 0.0, 1.0, 0.5, 1.0), 1.0);
        let pts = shaped([(0.0, [0.0], 0.5, 0.5), (10.0, [1.0], 0.5, 0.0)].into_iter()).unwrap();
        assert_eq!(pts.len(), SHAPED_SEGMENT_POINTS + 1);
        assert!(pts.windows(2).all(|w| w[0].0 < w[1].0));
    }
}
