//! OME-Zarr (NGFF) image metadata: the `multiscales` entry of a group's
//! attributes, read from `serde_json` values with every field checked.
//!
//! Parsed here rather than with `ome_zarr_metadata`: that crate keeps
//! `scale` and `translation` as `f32` (0.6 mm becomes 0.6000000238), and
//! its `deny_unknown_fields` refuses stores that add their own keys.

use serde_json::{Map, Value};

/// One axis of the array, as the multiscale names it.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Axis {
    pub name: String,
    /// "space", "time", "channel", another string, or none.
    pub kind: Option<String>,
    pub unit: Option<String>,
}

impl Axis {
    /// A spatial axis: typed "space", or untyped and named x, y or z.
    pub fn is_space(&self) -> bool {
        match &self.kind {
            Some(k) => k == "space",
            None => matches!(self.name.as_str(), "x" | "y" | "z"),
        }
    }
}

/// Where a multiscale image lives and how each level's voxels map to space.
#[derive(Clone, Debug)]
pub(crate) struct Image {
    /// NGFF version ("0.4", "0.5", …) as the store gives it.
    pub version: String,
    pub axes: Vec<Axis>,
    /// The levels (`datasets`), finest first as NGFF orders them.
    pub levels: Vec<Level>,
}

/// One level of a multiscale image.
#[derive(Clone, Debug)]
pub(crate) struct Level {
    /// Array path, relative to the image's group.
    pub path: String,
    /// Per array axis: physical coordinate = scale · index + translation,
    /// in the axes' units (the dataset's transformations, then the
    /// multiscale's).
    pub scale: Vec<f64>,
    pub translation: Vec<f64>,
    /// Why a level above 0 cannot be used (its transformations are not
    /// supported): the level is listed but not loaded. Level 0's errors are
    /// the image's.
    pub error: Option<String>,
}

/// The `multiscales` list and NGFF version of a group's attributes: under
/// `ome` (NGFF 0.5, Zarr v3) or at the top (NGFF ≤ 0.4).
pub(crate) fn multiscales(attrs: &Map<String, Value>) -> Option<(Option<String>, &Vec<Value>)> {
    if let Some(ome) = attrs.get("ome").and_then(Value::as_object) {
        let version = ome.get("version").and_then(Value::as_str).map(str::to_string);
        return ome.get("multiscales").and_then(Value::as_array).map(|m| (version, m));
    }
    attrs.get("multiscales").and_then(Value::as_array).map(|m| (None, m))
}

/// The first image of `multiscales` (a store of several images: the first,
/// as napari and Fiji open it). `Err` says what is wrong, for people.
pub(crate) fn image(version: Option<String>, list: &[Value]) -> Result<Image, String> {
    let m = list
        .first()
        .and_then(Value::as_object)
        .ok_or("'multiscales' is empty or not a list of objects")?;
    let version = version
        .or_else(|| m.get("version").and_then(Value::as_str).map(str::to_string))
        .unwrap_or_else(|| "unknown".into());
    let axes = axes(m.get("axes").ok_or("the multiscale has no 'axes'")?)?;
    let n = axes.len();
    let datasets = m
        .get("datasets")
        .and_then(Value::as_array)
        .filter(|d| !d.is_empty())
        .ok_or("the multiscale has no 'datasets'")?;
    // Each level's transformations, then the multiscale's own (applied after).
    let (s1, t1) = transforms(m.get("coordinateTransformations"), n)?;
    let mut levels = Vec::new();
    for (l, d) in datasets.iter().enumerate() {
        let path = d.get("path").and_then(Value::as_str).ok_or("a dataset has no 'path'")?;
        let (s0, t0, error) = match transforms(d.get("coordinateTransformations"), n) {
            Ok((s0, t0)) => (s0, t0, None),
            Err(e) if l > 0 => (vec![1.0; n], vec![0.0; n], Some(format!("dataset {l} ('{path}'): {e}"))),
            Err(e) => return Err(format!("dataset {l} ('{path}'): {e}")),
        };
        levels.push(Level {
            path: path.to_string(),
            scale: (0..n).map(|a| s1[a] * s0[a]).collect(),
            translation: (0..n).map(|a| s1[a] * t0[a] + t1[a]).collect(),
            error,
        });
    }
    Ok(Image { version, axes, levels })
}

fn axes(v: &Value) -> Result<Vec<Axis>, String> {
    let list = v.as_array().ok_or("'axes' is not a list")?;
    let mut out = Vec::with_capacity(list.len().min(8));
    for a in list {
        let axis = match a {
            // NGFF 0.3: names only.
            Value::String(s) => Axis {
                name: s.clone(),
                kind: None,
                unit: None,
            },
            Value::Object(o) => Axis {
                name: o.get("name").and_then(Value::as_str).ok_or("an axis has no 'name'")?.to_string(),
                kind: o.get("type").and_then(Value::as_str).map(str::to_string),
                unit: o.get("unit").and_then(Value::as_str).map(str::to_string),
            },
            _ => return Err("an axis is neither a name nor an object".into()),
        };
        out.push(axis);
        if out.len() > 5 {
            return Err(format!("{} axes (NGFF allows 2 to 5)", list.len()));
        }
    }
    Ok(out)
}

/// The scale and translation of a `coordinateTransformations` list (each
/// 1 and 0 when absent), one value per axis.
fn transforms(v: Option<&Value>, n: usize) -> Result<(Vec<f64>, Vec<f64>), String> {
    let mut scale = vec![1.0; n];
    let mut translation = vec![0.0; n];
    let Some(v) = v else {
        return Ok((scale, translation));
    };
    let list = v.as_array().ok_or("'coordinateTransformations' is not a list")?;
    for t in list {
        let kind = t
            .get("type")
            .and_then(Value::as_str)
            .ok_or("a coordinate transformation has no 'type'")?;
        match kind {
            "identity" => {}
            "scale" | "translation" => {
                if t.get("path").is_some() {
                    return Err(format!("a {kind} stored in a file ('path') is not supported"));
                }
                let values = numbers(t.get(kind), n).map_err(|e| format!("'{kind}': {e}"))?;
                if kind == "scale" {
                    // A scale after a translation scales the translation too.
                    for a in 0..n {
                        scale[a] *= values[a];
                        translation[a] *= values[a];
                    }
                } else {
                    for a in 0..n {
                        translation[a] += values[a];
                    }
                }
            }
            other => {
                return Err(format!(
                    "coordinate transformation '{other}' is not supported (only scale and translation)"
                ))
            }
        }
    }
    Ok((scale, translation))
}

/// Exactly `n` finite numbers.
pub(crate) fn numbers(v: Option<&Value>, n: usize) -> Result<Vec<f64>, String> {
    let list = v.and_then(Value::as_array).ok_or("missing or not a list")?;
    if list.len() != n {
        return Err(format!("{} values for {n} axes", list.len()));
    }
    list.iter()
        .map(|x| {
            x.as_f64()
                .filter(|f| f.is_finite())
                .ok_or_else(|| format!("{x} is not a finite number"))
        })
        .collect()
}

/// Millimetres per unit of a NGFF space unit (the UDUNITS-2 names NGFF lists).
pub(crate) fn mm_per_unit(unit: &str) -> Option<f64> {
    Some(match unit {
        "angstrom" => 1e-7,
        "attometer" => 1e-15,
        "centimeter" => 10.0,
        "decimeter" => 100.0,
        "exameter" => 1e21,
        "femtometer" => 1e-12,
        "foot" => 304.8,
        "gigameter" => 1e12,
        "hectometer" => 1e5,
        "inch" => 25.4,
        "kilometer" => 1e6,
        "megameter" => 1e9,
        "meter" => 1e3,
        "micrometer" => 1e-3,
        "mile" => 1_609_344.0,
        "millimeter" => 1.0,
        "nanometer" => 1e-6,
        "parsec" => 3.085_677_581_491_367e19,
        "petameter" => 1e18,
        "picometer" => 1e-9,
        "terameter" => 1e15,
        "yard" => 914.4,
        "yoctometer" => 1e-21,
        "yottameter" => 1e27,
        "zeptometer" => 1e-18,
        "zettameter" => 1e24,
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn transforms_compose_dataset_then_multiscale() {
        let attrs = json!({"multiscales": [{
            "version": "0.4",
            "axes": [{"name": "z", "type": "space", "unit": "micrometer"}, {"name": "y", "type": "space"}, "x"],
            "datasets": [{"path": "0", "coordinateTransformations": [
                {"type": "scale", "scale": [2.0, 0.5, 0.25]},
                {"type": "translation", "translation": [1.0, 2.0, 3.0]}]}],
            "coordinateTransformations": [{"type": "scale", "scale": [10.0, 1.0, 1.0]}]
        }]});
        let (v, list) = multiscales(attrs.as_object().unwrap()).unwrap();
        let img = image(v, list).unwrap();
        assert_eq!(img.version, "0.4");
        assert_eq!(img.levels[0].scale, vec![20.0, 0.5, 0.25]);
        assert_eq!(img.levels[0].translation, vec![10.0, 2.0, 3.0]);
        assert!(img.axes.iter().all(Axis::is_space));
        assert_eq!(img.axes[0].unit.as_deref(), Some("micrometer"));
    }

    #[test]
    fn bad_metadata_is_an_error_not_a_panic() {
        for bad in [
            json!([]),
            json!([{"axes": [], "datasets": []}]),
            json!([{"axes": ["z", "y", "x"], "datasets": [{"path": "0", "coordinateTransformations": [{"type": "scale", "scale": [1, 2]}]}]}]),
            json!([{"axes": ["z", "y", "x"], "datasets": [{"path": "0", "coordinateTransformations": [{"type": "affine"}]}]}]),
            json!([{"axes": ["z", "y", "x"], "datasets": [{"path": "0", "coordinateTransformations": [{"type": "scale", "scale": [1, "a", 1]}]}]}]),
            json!([{"axes": ["a", "b", "c", "d", "e", "f"], "datasets": [{"path": "0"}]}]),
            json!([{"axes": 3, "datasets": [{"path": "0"}]}]),
        ] {
            assert!(image(None, bad.as_array().unwrap()).is_err(), "{bad}");
        }
        assert_eq!(mm_per_unit("micrometer"), Some(1e-3));
        assert_eq!(mm_per_unit("pixel"), None);
    }
}
