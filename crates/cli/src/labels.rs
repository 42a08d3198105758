//! `--labels`, `--label-mode` and `--label-colors`: the label map and its
//! table, for `render` and `info`.

use std::path::Path;

use anyhow::{Context, Result};
use brickcast_io::labels::{load_labels, LoadedLabels};
use brickcast_io::LoadOptions;

/// Most bytes read from a `--label-colors` file (a table of 65535 labels is well under).
const MAX_COLORS_BYTES: u64 = 16 << 20;

/// The label map at `path` with the edits of `colors` applied.
pub fn load(path: &Path, colors: Option<&Path>) -> Result<LoadedLabels> {
    let mut l = load_labels(path, &LoadOptions::default()).context("--labels")?;
    if let Some(c) = colors {
        let text = brickcast_io::text::read_text_capped(c, MAX_COLORS_BYTES).with_context(|| format!("--label-colors {}", c.display()))?;
        l.table
            .apply_json(&text)
            .with_context(|| format!("--label-colors {}", c.display()))?;
    }
    for n in &l.notes {
        eprintln!("labels: {n}");
    }
    Ok(l)
}

/// One row per label of the table: value, name, colour, opacity,
/// visibility, voxels and volume in mL (0 voxels: in the table, not in the map).
pub fn rows(l: &LoadedLabels) -> Vec<brickcast_core::labels::LabelRow> {
    l.map.rows(&l.table)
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
    for r in rows(l) {
        let hex: String = r.color.iter().map(|c| format!("{:02x}", (c * 255.0).round() as u8)).collect();
        println!("  {:>5}  #{hex}  {:>10} voxels  {:>10.2} mL  {}", r.value, r.voxels, r.ml, r.name);
    }
}
