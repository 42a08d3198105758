//! Class lists: the names (and colours) of a label map's values kept beside
//! it in a text file, as segmentation tools write them. Beyond the paper.
//!
//! Three line formats are read, told apart per line:
//!
//! - **CSV** (or tab-separated): `value,name[,r,g,b[,a]]`, what a
//!   TotalSegmentator class map saved as CSV looks like (`1,spleen`); a first
//!   line whose value is not a number is a header and skipped.
//! - **Slicer colour table** (`.ctbl`, `.txt`): `value name r g b a`,
//!   whitespace-separated, colour and opacity 0–255.
//! - **ITK-SNAP label description**: `value r g b a visible mesh "name"`,
//!   with `a` in [0, 1] and the name quoted.
//!
//! `#` starts a comment line. Colours are 0–255 when any component exceeds
//! 1, else in [0, 1]. Value 0 (the background) is skipped: no tool draws it.
//! A listed value the map does not hold is counted, not an error (one class
//! list serves every mask of a model), and a map value the list lacks keeps
//! its palette entry.

use super::{Label, LabelError, LabelTable};

/// One parsed line.
#[derive(Clone, Debug, PartialEq)]
struct Class {
    value: u16,
    name: String,
    /// In [0, 1].
    color: Option<[f64; 3]>,
    /// In [0, 1].
    opacity: Option<f64>,
    visible: Option<bool>,
}

/// What [`LabelTable::apply_class_list`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ClassListReport {
    /// Labels of the table that the list named.
    pub applied: usize,
    /// Values the list names that the table does not hold.
    pub absent: usize,
}

impl LabelTable {
    /// Names, colours and opacities from a class list (module doc). A line
    /// that does not parse is an error naming its number.
    pub fn apply_class_list(&mut self, text: &str) -> Result<ClassListReport, LabelError> {
        let mut report = ClassListReport::default();
        let mut seen_data = false;
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let class = match parse_line(line) {
                Ok(c) => c,
                // A header: the first line, with no number where the value goes.
                Err(_) if !seen_data && !first_field(line).chars().any(|c| c.is_ascii_digit()) => continue,
                Err(e) => return Err(LabelError::BadTable(format!("class list line {}: {e}", n + 1))),
            };
            seen_data = true;
            if class.value == 0 {
                continue;
            }
            let Some(old) = self.get(class.value) else {
                report.absent += 1;
                continue;
            };
            let mut l: Label = old.clone();
            l.name = class.name;
            if let Some(c) = class.color {
                l.color = c.map(|x| x as f32);
            }
            if let Some(a) = class.opacity {
                l.opacity = a as f32;
            }
            if let Some(v) = class.visible {
                l.visible = v;
            }
            self.insert(class.value, l).map_err(|e| match e {
                LabelError::BadTable(m) => LabelError::BadTable(format!("class list line {}: {m}", n + 1)),
                e => e,
            })?;
            report.applied += 1;
        }
        Ok(report)
    }
}

impl LabelTable {
    /// A `--label-colors` file's text: the JSON edits of
    /// [`LabelTable::apply_json`] when it starts with `{`, else a class list.
    /// Returns the class list's report, `None` for JSON.
    pub fn apply_colors(&mut self, text: &str) -> Result<Option<ClassListReport>, LabelError> {
        if text.trim_start().starts_with('{') {
            self.apply_json(text).map(|()| None)
        } else {
            self.apply_class_list(text).map(Some)
        }
    }
}

fn first_field(line: &str) -> &str {
    line.split([',', '\t', ' ']).next().unwrap_or("")
}

fn parse_line(line: &str) -> Result<Class, String> {
    if line.contains(',') || line.contains('\t') {
        let sep = if line.contains(',') { ',' } else { '\t' };
        let f: Vec<&str> = line.split(sep).map(|s| s.trim().trim_matches('"')).collect();
        csv(&f)
    } else if let Some(q) = line.find('"') {
        let name = line[q..].trim().trim_matches('"').to_string();
        let f: Vec<&str> = line[..q].split_whitespace().collect();
        itk_snap(&f, name)
    } else {
        let f: Vec<&str> = line.split_whitespace().collect();
        slicer(&f)
    }
}

fn value(s: &str) -> Result<u16, String> {
    s.parse::<u16>()
        .map_err(|_| format!("'{s}' is not a label value (a whole number 0-65535)"))
}

fn number(s: &str, what: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
        _ => Err(format!("{what} '{s}' is not a number >= 0")),
    }
}

fn rgb(f: &[&str]) -> Result<[f64; 3], String> {
    Ok([number(f[0], "red")?, number(f[1], "green")?, number(f[2], "blue")?])
}

/// `value,name[,r,g,b[,a]]`; `a` 0–255 when the colour is, else [0, 1].
fn csv(f: &[&str]) -> Result<Class, String> {
    if !matches!(f.len(), 2 | 5 | 6) || f[1].is_empty() {
        return Err(format!("expected value,name[,r,g,b[,a]], got {} fields", f.len()));
    }
    let color = if f.len() >= 5 { Some(rgb(&f[2..5])?) } else { None };
    let scale = if color.is_some_and(|c| c.iter().any(|&x| x > 1.0)) {
        255.0
    } else {
        1.0
    };
    let opacity = match f.get(5) {
        Some(a) => Some(number(a, "opacity")? / scale),
        None => None,
    };
    let color = color.map(|c| c.map(|x| x / scale));
    Ok(Class {
        value: value(f[0])?,
        name: f[1].to_string(),
        color,
        opacity,
        visible: None,
    })
}

/// Slicer: `value name r g b a`, colour and opacity 0–255.
fn slicer(f: &[&str]) -> Result<Class, String> {
    if f.len() != 6 {
        return Err(format!(
            "expected 'value name r g b a' (Slicer), 'value r g b a vis mesh \"name\"' (ITK-SNAP) or CSV, got {} fields",
            f.len()
        ));
    }
    let c = rgb(&f[2..5])?;
    Ok(Class {
        value: value(f[0])?,
        name: f[1].to_string(),
        color: Some(c.map(|x| x / 255.0)),
        opacity: Some(number(f[5], "opacity")? / 255.0),
        visible: None,
    })
}

/// ITK-SNAP: `value r g b a visible mesh "name"`, colour 0–255, `a` in [0, 1].
fn itk_snap(f: &[&str], name: String) -> Result<Class, String> {
    if f.len() != 7 {
        return Err(format!(
            "expected ITK-SNAP's 'value r g b a vis mesh \"name\"', got {} fields before the name",
            f.len()
        ));
    }
    let c = rgb(&f[1..4])?;
    let visible = match f[5] {
        "0" => false,
        "1" => true,
        v => return Err(format!("visibility '{v}' is not 0 or 1")),
    };
    Ok(Class {
        value: value(f[0])?,
        name,
        color: Some(c.map(|x| x / 255.0)),
        opacity: Some(number(f[4], "opacity")?),
        visible: Some(visible),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_three_formats_name_and_colour_labels() {
        let mut t = LabelTable::with_palette([1, 2, 3, 5]);
        let csv = "value,name\n1,spleen\n2,kidney_right\n# a comment\n\n3,kidney_left,255,0,0\n4,gallbladder\n";
        assert_eq!(t.apply_class_list(csv).unwrap(), ClassListReport { applied: 3, absent: 1 });
        assert_eq!(t.get(1).unwrap().name, "spleen");
        assert_eq!(t.get(3).unwrap().color, [1.0, 0.0, 0.0]);
        assert_eq!(t.get(5).unwrap().name, "label 5");

        let slicer = "# Color table\n0 Background 0 0 0 0\n5 liver 221 130 101 255\n";
        assert_eq!(t.apply_class_list(slicer).unwrap(), ClassListReport { applied: 1, absent: 0 });
        let l5 = t.get(5).unwrap();
        assert_eq!((l5.name.as_str(), l5.opacity), ("liver", 1.0));
        assert!((l5.color[0] - 221.0 / 255.0).abs() < 1e-6);

        let itk = "    2   255    0    0        0.5  0  1    \"Right kidney\"\n";
        t.apply_class_list(itk).unwrap();
        let l2 = t.get(2).unwrap();
        assert_eq!((l2.name.as_str(), l2.opacity, l2.visible), ("Right kidney", 0.5, false));
    }

    #[test]
    fn bad_lines_are_errors_naming_the_line() {
        let t = LabelTable::with_palette([1, 2]);
        for (text, want) in [
            ("1,spleen\nx,liver\n", "line 2: 'x' is not a label value"),
            ("1,spleen,1,2\n", "line 1: expected value,name"),
            ("70000,big\n", "'70000' is not a label value"),
            ("1 liver 300 0 0 255\n", "line 1: label 1: colour"),
            ("1 liver 0 0\n", "got 4 fields"),
            ("1 255 0 0 1 2 1 \"a\"\n", "visibility '2'"),
            ("1,a,nan,0,0\n", "red 'nan'"),
        ] {
            let e = t.clone().apply_class_list(text).unwrap_err().to_string();
            assert!(e.contains(want), "{text:?}: {e}");
        }
    }
}
