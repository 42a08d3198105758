//! `--labels`, `--label-mode` and `--label-colors`: the label map and its
//! table, for `render` and `info`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use brickcast_io::labels::{load_labels, LoadedLabels};
use brickcast_io::LoadOptions;

/// The label map at `path` with the edits of `colors` applied in order.
pub fn load(path: &Path, colors: &[PathBuf]) -> Result<LoadedLabels> {
    let mut l = load_labels(path, &LoadOptions::default()).context("--labels")?;
    for c in colors {
        l.apply_colors_file(c).context("--label-colors")?;
    }
    for n in &l.notes {
        eprintln!("labels: {n}");
    }
    Ok(l)
}

/// One row per label of the table: value, name, colour, opacity,
/// visibility, voxels and volume in mL (0 voxels: in the table, not in the map).
pub fn rows(l: &LoadedLabels) -> Vec<serde_json::Value> {
    l.map.rows(&l.table).iter().map(|r| serde_json::json!(r)).collect()
}

/// The label table as `info` prints it.
pub fn print(l: &LoadedLabels) {
    let d = l.map.dims();
    println!(
        "labels      {} in {} layer(s), {} x {} x {} grid ({})",
        l.table.len(),
        l.map.layers().len(),
        d[0],
        d[1],
        d[2],
        l.format
    );
    for r in l.map.rows(&l.table) {
        let hex: String = r.label.color.iter().map(|c| format!("{:02x}", (c * 255.0).round() as u8)).collect();
        println!(
            "  {:>5}  #{hex}  {:>10} voxels  {:>10.2} mL  {}",
            r.value, r.voxels, r.ml, r.label.name
        );
    }
}
