//! Entry-point buffer (paper §5.2): where each ray first meets the visible
//! volume, found by projecting the non-transparent blocks and octree nodes
//! onto the image plane with one rasterized *template* per octree level.
//!
//! Orthographic views only: all nodes of one level have the same shape, so
//! the depth of a node's front faces at a pixel is the template's depth at
//! that pixel's offset plus the node's depth. The paper translates the
//! template by the node's projected position; that is exact only for whole-
//! pixel translations. To stay *conservative* (an entry point never lies
//! behind a visible sample) each template is rasterized for the node box
//! dilated by one pixel footprint plus a 0.01-voxel margin: the ray of a
//! pixel shifted by less than a pixel from the template's grid then still
//! enters the dilated box no later than it enters the real one, and with
//! the margin no sample before the entry can round into a visible cell.
//! Nodes are projected recursively (a visible node whose eight children are
//! all visible is projected whole), keeping the nearest depth per pixel.
//!
//! Perspective views: templates do not hold (the projected shape changes
//! with position). There rays start at the volume's box and the kernel's
//! node skipping jumps over the transparent blocks and nodes in front of the
//! visible volume, which is correct by the same argument.

use rayon::prelude::*;

use super::NodeVisibility;
use crate::ray::{clip_to_box, OrthoBasis};
use crate::volume::{BrickGrid, FACE_MARGIN};

/// Per-pixel ray parameter (samples from the image plane) of the first
/// possibly visible point; `+inf` where the ray meets nothing visible.
#[derive(Clone, Debug)]
pub struct EntryPoints {
    pub width: usize,
    pub height: usize,
    pub t: Vec<f32>,
}

/// A template: entry parameters of the rays of a window of pixel offsets
/// into one dilated node box placed at the origin.
struct Template {
    a0: i64,
    b0: i64,
    w: usize,
    h: usize,
    t: Vec<f32>,
}

fn solve3(m: [[f64; 3]; 3], r: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(m);
    if d.abs() < 1e-300 {
        return None;
    }
    // Cramer's rule on the columns.
    Some(std::array::from_fn(|c| {
        let mut mc = m;
        for r_ in 0..3 {
            mc[r_][c] = r[r_];
        }
        det(mc) / d
    }))
}

/// Pixel coordinates (α, β) and depth γ of voxel point `x` relative to the
/// pixel grid: `x = origin + α du + β dv + γ step`.
fn project(b: &OrthoBasis, x: [f64; 3]) -> Option<[f64; 3]> {
    let m = [
        [b.du[0], b.dv[0], b.step[0]],
        [b.du[1], b.dv[1], b.step[1]],
        [b.du[2], b.dv[2], b.step[2]],
    ];
    solve3(m, [x[0] - b.origin[0], x[1] - b.origin[1], x[2] - b.origin[2]])
}

/// Largest brick template, in pixels (64 MiB of `f32`).
const MAX_TEMPLATE_PIXELS: f64 = (1u64 << 24) as f64;

fn template(b: &OrthoBasis, size: [f64; 3]) -> Option<Template> {
    // Dilation: one pixel footprint per axis, plus the margin.
    let dil: [f64; 3] = std::array::from_fn(|a| b.du[a].abs() + b.dv[a].abs() + FACE_MARGIN);
    let lo: [f64; 3] = std::array::from_fn(|a| -dil[a]);
    let hi: [f64; 3] = std::array::from_fn(|a| size[a] + dil[a]);
    let zero = OrthoBasis { origin: [0.0; 3], ..*b };
    let (mut amin, mut amax, mut bmin, mut bmax) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for c in 0..8 {
        let x = [0, 1, 2].map(|a| if c >> a & 1 == 1 { hi[a] } else { lo[a] });
        let p = project(&zero, x)?;
        amin = amin.min(p[0]);
        amax = amax.max(p[0]);
        bmin = bmin.min(p[1]);
        bmax = bmax.max(p[1]);
    }
    // A brick that covers more than this many pixels (an absurd zoom or
    // spacing) gets no template: the frame renders without entry points,
    // which gives the same image, rather than overflowing or allocating
    // gigabytes here.
    let span = (amax - amin + 4.0) * (bmax - bmin + 4.0);
    if !(span.is_finite() && span <= MAX_TEMPLATE_PIXELS) {
        return None;
    }
    let (a0, b0) = (amin.floor() as i64 - 1, bmin.floor() as i64 - 1);
    let (w, h) = ((amax.ceil() as i64 + 2 - a0) as usize, (bmax.ceil() as i64 + 2 - b0) as usize);
    let mut t = vec![f32::INFINITY; w * h];
    for y in 0..h {
        for x in 0..w {
            let (pa, pb) = ((a0 + x as i64) as f64, (b0 + y as i64) as f64);
            let o: [f64; 3] = std::array::from_fn(|a| pa * b.du[a] + pb * b.dv[a]);
            let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
            clip_to_box(o, b.step, lo, hi, &mut t0, &mut t1);
            if t0 <= t1 {
                // Round down: stays conservative in f32.
                t[y * w + x] = (t0 - 1e-3).floor() as f32;
            }
        }
    }
    Some(Template { a0, b0, w, h, t })
}

/// The templates of one pixel grid, one per octree level: what depends on
/// the view and the image size only, so the strips of one frame (a still
/// rendered in strips of rows) share them. Rasterizing them is most of the
/// cost of the entry points of a large image.
pub struct Templates {
    /// `du`, `dv`, `step` (bits) and the finest level: what they were made for.
    key: ([u64; 9], u32),
    levels: Vec<Template>,
}

impl Templates {
    /// The templates of `basis`'s grid for the node sizes of levels
    /// `0..=fine`; `None` when a node would cover too many pixels.
    pub fn new(basis: &OrthoBasis, grid: &BrickGrid, fine: u32) -> Option<Templates> {
        let levels = (0..=fine)
            .map(|l| template(basis, grid.node_edge(l).map(|e| e as f64)))
            .collect::<Option<Vec<_>>>()?;
        Some(Templates {
            key: Self::key(basis, fine),
            levels,
        })
    }

    fn key(b: &OrthoBasis, fine: u32) -> ([u64; 9], u32) {
        let v = [b.du, b.dv, b.step];
        (std::array::from_fn(|i| v[i / 3][i % 3].to_bits()), fine)
    }

    /// Whether these are the templates of `basis` down to level `fine` (of
    /// the same renderer's grid).
    pub fn fit(&self, basis: &OrthoBasis, fine: u32) -> bool {
        self.key == Self::key(basis, fine)
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.levels.iter().map(|t| t.t.len() * 4).sum()
    }
}

/// Projects the visible nodes of every block onto the image: `height` rows
/// from the frame's row `first_row` (`basis` is the frame's; a strip's entry
/// points are those of the same rows of the whole frame), with `templates`
/// made for `basis` and `levels.1`.
///
/// `levels = (coarsest, finest)` octree levels whose visibility is used
/// (`(0, 0)`: block granularity, the paper's first variant). `None` when
/// there is no memory for the buffer: the frame renders without entry
/// points, which only skip empty space (the image is the same).
pub fn build(
    templates: &Templates,
    basis: &OrthoBasis,
    width: usize,
    (first_row, height): (usize, usize),
    grid: &BrickGrid,
    nodes: &NodeVisibility,
    levels: (u32, u32),
) -> Option<EntryPoints> {
    let (coarse, fine) = levels;
    debug_assert!(templates.fit(basis, fine));
    let templates = &templates.levels;
    // Every visible node to project: (level, voxel origin).
    let stamps: Vec<(u32, [usize; 3])> = (0..grid.count())
        .into_par_iter()
        .flat_map_iter(|block| {
            let mut out = Vec::new();
            let node = Node {
                block,
                level: 0,
                c: [0; 3],
            };
            collect(nodes, grid, node, (coarse, fine), &mut out);
            out
        })
        .collect();
    // Memory short: no entry points, the same image (they only skip empty space).
    let mut t = crate::memory::filled(width * height, f32::INFINITY, String::new).ok()?;
    // Rows in bands: every band stamps all nodes, clipped to its rows.
    let band = 16usize;
    t.par_chunks_mut(width * band).enumerate().for_each(|(bi, rows)| {
        // The frame's rows (those the stamps are projected in).
        let y0 = (first_row + bi * band) as i64;
        let y1 = y0 + (rows.len() / width) as i64;
        for (l, origin) in &stamps {
            let tp = &templates[*l as usize];
            let Some(p) = project(basis, origin.map(|v| v as f64)) else {
                continue;
            };
            let (fa, fb) = (p[0].floor() as i64, p[1].floor() as i64);
            let depth = p[2] as f32;
            let (px0, py0) = (fa + tp.a0, fb + tp.b0);
            let ys = py0.max(y0)..(py0 + tp.h as i64).min(y1);
            let xs = px0.max(0)..(px0 + tp.w as i64).min(width as i64);
            for y in ys {
                let trow = &tp.t[((y - py0) as usize) * tp.w..][..tp.w];
                let orow = &mut rows[((y - y0) as usize) * width..][..width];
                for x in xs.clone() {
                    let v = trow[(x - px0) as usize] + depth;
                    let o = &mut orow[x as usize];
                    if v < *o {
                        *o = v;
                    }
                }
            }
        }
    });
    Some(EntryPoints { width, height, t })
}

/// One octree node of one block.
#[derive(Clone, Copy)]
struct Node {
    block: usize,
    level: u32,
    /// Node coordinates at `level`.
    c: [usize; 3],
}

/// Recursively lists the nodes to project: a visible node at the finest
/// level, or one whose children are all visible, is projected whole.
fn collect(nodes: &NodeVisibility, grid: &BrickGrid, n: Node, (coarse, fine): (u32, u32), out: &mut Vec<(u32, [usize; 3])>) {
    let Node { block, level, c } = n;
    if level >= coarse && !nodes.visible(block, BrickGrid::node(level, c)) {
        return;
    }
    let origin = || grid.node_origin(grid.origin(block), level, c);
    if level == fine {
        out.push((level, origin()));
        return;
    }
    let child = |o: usize| [2 * c[0] + (o & 1), 2 * c[1] + (o >> 1 & 1), 2 * c[2] + (o >> 2 & 1)];
    let all_visible = level >= coarse && (0..8).all(|o| nodes.visible(block, BrickGrid::node(level + 1, child(o))));
    if all_visible {
        out.push((level, origin()));
        return;
    }
    for o in 0..8 {
        let node = Node {
            block,
            level: level + 1,
            c: child(o),
        };
        collect(nodes, grid, node, (coarse, fine), out);
    }
}
