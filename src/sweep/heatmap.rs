//! Heat maps of the cost over 2-D slices of the gain space, drawn as PNG.
//!
//! For a pair of swept gains `(x, y)`, each cell shows the lowest cost of the gain sets
//! that fall in it: for a 2-D grid exactly one gain set per cell; with more gains, the
//! best over the others; for sampled methods, `output.heatmap_bins` bins per axis (log
//! bins for log-scaled gains). Low cost is yellow, high cost dark blue (viridis, log
//! colour scale when the costs span more than a factor of 10); black cells: every drone
//! failed; grey: no gain set there; a red dot: some drones of that cell's best gain set
//! failed; a white-and-black frame marks the best cell. Axis ticks and labels are drawn with a
//! built-in 5 × 7 bitmap font.

use super::font::Canvas;
use super::gains::GainName;
use super::run::GainSetResult;
use super::spec::{Dimension, Method, Scale, SweepSpec};
use crate::error::Result;

/// One heat map, encoded.
#[derive(Clone, Debug)]
pub struct Heatmap {
    /// File name, `heatmap_<x>_<y>.png`.
    pub file: String,
    /// Horizontal gain.
    pub x: GainName,
    /// Vertical gain.
    pub y: GainName,
    /// PNG bytes.
    pub png: Vec<u8>,
}

/// Most heat maps drawn when `output.heatmaps` does not list them.
pub const MAX_DEFAULT_HEATMAPS: usize = 6;

/// How one axis is cut into bins.
enum Bins {
    /// One bin per grid value (sorted).
    Values(Vec<f32>),
    /// `n` equal bins in the value or its logarithm.
    Range { min: f64, max: f64, log: bool, n: usize },
}

impl Bins {
    fn new(d: &Dimension, method: Method, n: usize) -> Bins {
        if method == Method::Grid {
            let mut v = d.values.clone();
            v.sort_by(f32::total_cmp);
            v.dedup();
            return Bins::Values(v);
        }
        let n = if d.min == d.max { 1 } else { n };
        Bins::Range { min: d.min, max: d.max, log: d.scale == Scale::Log, n }
    }

    fn len(&self) -> usize {
        match self {
            Bins::Values(v) => v.len(),
            Bins::Range { n, .. } => *n,
        }
    }

    fn unit(&self, v: f64) -> f64 {
        match *self {
            Bins::Range { min, max, log, .. } if max > min => {
                if log {
                    (v / min).ln() / (max / min).ln()
                } else {
                    (v - min) / (max - min)
                }
            }
            _ => 0.0,
        }
    }

    fn index(&self, v: f32) -> usize {
        match self {
            Bins::Values(vals) => vals.partition_point(|&x| x < v).min(vals.len() - 1),
            Bins::Range { n, .. } => ((self.unit(v as f64) * *n as f64) as usize).min(n - 1),
        }
    }

    fn center(&self, k: usize) -> f64 {
        match *self {
            Bins::Values(ref v) => v[k] as f64,
            Bins::Range { min, max, log, n } => {
                let u = (k as f64 + 0.5) / n as f64;
                if log {
                    (min.ln() + (max / min).ln() * u).exp()
                } else {
                    min + (max - min) * u
                }
            }
        }
    }
}

/// A compact label: three significant digits, or `1.2e-3` outside [0.01, 1000).
pub fn fmt_num(v: f64) -> String {
    if !v.is_finite() {
        return "inf".into();
    }
    let a = v.abs();
    if a == 0.0 {
        return "0".into();
    }
    if (0.01..1000.0).contains(&a) {
        let decimals = (2 - a.log10().floor() as i32).max(0) as usize;
        let s = format!("{v:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        format!("{v:.1e}")
    }
}

/// Viridis at `t ∈ [0, 1]` (0 dark blue, 1 yellow), from 5 control points.
fn viridis(t: f64) -> [u8; 3] {
    const P: [[f64; 3]; 5] =
        [[68.0, 1.0, 84.0], [59.0, 82.0, 139.0], [33.0, 145.0, 140.0], [94.0, 201.0, 98.0], [253.0, 231.0, 37.0]];
    let x = t.clamp(0.0, 1.0) * 4.0;
    let k = (x.floor() as usize).min(3);
    let f = x - k as f64;
    std::array::from_fn(|c| (P[k][c] + (P[k + 1][c] - P[k][c]) * f).round() as u8)
}

/// The pairs of dimensions to draw (indices into `dims`).
fn pairs(spec: &SweepSpec, dims: &[Dimension]) -> Vec<(usize, usize)> {
    let pos = |name: &str| dims.iter().position(|d| d.name.to_string() == name);
    match &spec.output.heatmaps {
        Some(list) => list.iter().filter_map(|[a, b]| Some((pos(a)?, pos(b)?))).collect(),
        None => {
            let mut v = Vec::new();
            for a in 0..dims.len() {
                for b in a + 1..dims.len() {
                    v.push((a, b));
                }
            }
            v.truncate(MAX_DEFAULT_HEATMAPS);
            v
        }
    }
}

/// Heat maps of `rows` (none for a single swept gain or no rows).
pub fn heatmaps(spec: &SweepSpec, dims: &[Dimension], rows: &[GainSetResult]) -> Result<Vec<Heatmap>> {
    if rows.is_empty() {
        return Ok(Vec::new());
    }
    let bins = spec.output.heatmap_bins.clamp(2, 256) as usize;
    let mut out = Vec::new();
    for (a, b) in pairs(spec, dims) {
        let bx = Bins::new(&dims[a], spec.sweep.method, bins);
        let by = Bins::new(&dims[b], spec.sweep.method, bins);
        let (nx, ny) = (bx.len(), by.len());
        // Per cell: the best row's position in `rows`.
        let mut cell: Vec<Option<usize>> = vec![None; nx * ny];
        for (k, r) in rows.iter().enumerate() {
            let c = by.index(r.gains[b]) * nx + bx.index(r.gains[a]);
            let better = match cell[c] {
                None => true,
                Some(j) => r.cost.total_cmp(&rows[j].cost).is_lt(),
            };
            if better {
                cell[c] = Some(k);
            }
        }
        let file = format!("heatmap_{}_{}.png", dims[a].name, dims[b].name);
        let png = draw((a, &dims[a].name), (b, &dims[b].name), &bx, &by, &cell, rows)
            .map_err(|source| crate::Error::Io { path: file.clone().into(), source })?;
        out.push(Heatmap { file, x: dims[a].name, y: dims[b].name, png });
    }
    Ok(out)
}

fn draw(
    (ia, xname): (usize, &GainName),
    (ib, yname): (usize, &GainName),
    bx: &Bins,
    by: &Bins,
    cell: &[Option<usize>],
    rows: &[GainSetResult],
) -> std::io::Result<Vec<u8>> {
    const S: i64 = 2; // font scale: 12 px per character, 14 px tall
    const BG: [u8; 3] = [255, 255, 255];
    const INK: [u8; 3] = [20, 20, 20];
    let (nx, ny) = (bx.len() as i64, by.len() as i64);
    let px = (480 / nx.max(ny)).clamp(6, 48);
    let (pw, ph) = (nx * px, ny * px);
    let ticks = |n: i64| -> Vec<i64> {
        if n <= 8 {
            (0..n).collect()
        } else {
            let mut v: Vec<i64> = (0..5).map(|k| (k * (n - 1) + 2) / 4).collect();
            v.dedup();
            v
        }
    };
    let ylabels: Vec<(i64, String)> = ticks(ny).into_iter().map(|k| (k, fmt_num(by.center(k as usize)))).collect();
    let ylw = ylabels.iter().map(|(_, s)| Canvas::text_width(s, S)).max().unwrap_or(0);
    let finite: Vec<f64> = cell.iter().flatten().map(|&k| rows[k].cost).filter(|c| c.is_finite()).collect();
    let (cmin, cmax) = finite.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &c| (lo.min(c), hi.max(c)));
    let log = cmin > 0.0 && cmax > 10.0 * cmin;
    let f = |c: f64| if log { c.ln() } else { c };
    let shade = |c: f64| {
        if !c.is_finite() {
            [0, 0, 0]
        } else if cmax > cmin {
            viridis(1.0 - (f(c) - f(cmin)) / (f(cmax) - f(cmin)))
        } else {
            viridis(1.0)
        }
    };
    let best = cell
        .iter()
        .enumerate()
        .filter_map(|(c, k)| k.map(|k| (c, k)))
        .min_by(|a, b| rows[a.1].cost.total_cmp(&rows[b.1].cost).then(rows[a.1].index.cmp(&rows[b.1].index)));

    let (left, top) = (16 + ylw + 10, 16 + 3 * 18 + 6);
    let cbar_x = left + pw + 24;
    let clabels = [fmt_num(cmin), fmt_num(cmax)];
    let clw = clabels.iter().map(|s| Canvas::text_width(s, S)).max().unwrap_or(0);
    let width = (cbar_x + 20 + 8 + clw + 16)
        .max(left + Canvas::text_width("min over the other gains; black: all failed", 1) + 16);
    let height = top + ph + 18 + 22 + 14 + 16 + 10 + 16;
    let mut cv = Canvas::new(width as u32, height as u32, BG);

    cv.text(16, 12, &format!("cost: {yname} vs {xname}"), S, INK);
    if let Some((_, k)) = best {
        let r = &rows[k];
        cv.text(
            16,
            12 + 18,
            &format!(
                "best: {xname} = {}, {yname} = {}, cost {} (gain set {})",
                fmt_num(r.gains[ia] as f64),
                fmt_num(r.gains[ib] as f64),
                fmt_num(r.cost),
                r.index
            ),
            1,
            INK,
        );
    }
    cv.text(left - ylw - 10, top - 18, &format!("{yname}"), S, INK);

    for gy in 0..ny {
        for gx in 0..nx {
            let (x, y) = (left + gx * px, top + (ny - 1 - gy) * px);
            match cell[(gy * nx + gx) as usize] {
                None => cv.fill(x, y, px, px, [200, 200, 200]),
                Some(k) => {
                    cv.fill(x, y, px, px, shade(rows[k].cost));
                    let fr = rows[k].stats.failure_rate();
                    if fr > 0.0 && rows[k].cost.is_finite() && px >= 6 {
                        let d = (px / 3).max(2);
                        cv.fill(x + (px - d) / 2, y + (px - d) / 2, d, d, [220, 30, 30]);
                    }
                }
            }
        }
    }
    if let Some((c, _)) = best {
        let (gx, gy) = (c as i64 % nx, c as i64 / nx);
        let (x, y) = (left + gx * px, top + (ny - 1 - gy) * px);
        cv.frame(x - 2, y - 2, px + 4, px + 4, 2, [0, 0, 0]);
        cv.frame(x, y, px, px, 2, [255, 255, 255]);
    }
    cv.frame(left - 1, top - 1, pw + 2, ph + 2, 1, INK);
    for (k, s) in &ylabels {
        let y = top + (ny - 1 - k) * px + px / 2 - 7;
        cv.text(left - 10 - Canvas::text_width(s, S), y, s, S, INK);
        cv.fill(left - 6, y + 6, 5, 2, INK);
    }
    for k in ticks(nx) {
        let s = fmt_num(bx.center(k as usize));
        let cx = left + k * px + px / 2;
        cv.fill(cx - 1, top + ph + 1, 2, 5, INK);
        cv.text(cx - Canvas::text_width(&s, S) / 2, top + ph + 8, &s, S, INK);
    }
    let xn = xname.to_string();
    cv.text(left + pw / 2 - Canvas::text_width(&xn, S) / 2, top + ph + 30, &xn, S, INK);
    cv.text(left, top + ph + 54, "min over the other gains; black: all failed", 1, INK);
    cv.text(left, top + ph + 64, "red dot: some failed; grey: no gain set", 1, INK);

    // Colour bar: best (lowest cost) at the top.
    for y in 0..ph {
        let t = 1.0 - y as f64 / (ph - 1).max(1) as f64;
        cv.fill(cbar_x, top + y, 20, 1, viridis(t));
    }
    cv.frame(cbar_x - 1, top - 1, 22, ph + 2, 1, INK);
    cv.text(cbar_x + 28, top, &clabels[0], S, INK);
    cv.text(cbar_x + 28, top + ph - 14, &clabels[1], S, INK);
    if log {
        cv.text(cbar_x, top - 14, "log", 1, INK);
    }
    cv.png()
}
