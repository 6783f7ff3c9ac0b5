//! Static SVG line plots of trajectories.
//!
//! A [`Plot`] is a title, two axis labels (with units), one or more [`Series`], optional
//! vertical dashed markers at phase boundaries and an optional fixed y range. [`Plot::to_svg`]
//! renders it as a standalone SVG document of [`WIDTH`] × [`HEIGHT`] pixels: light grid lines
//! at "nice" tick values ([`nice_ticks`]), compact tick labels, a legend to the right of the
//! plot area and a colour-blind-friendly palette (Okabe–Ito) cycling per series.
//! [`panel_svg`] puts several plots in one SVG, one or two columns wide.
//!
//! Non-finite values break a line (a new path segment starts after them) instead of being drawn
//! at 0; a plot without any finite point is drawn as an empty frame with a "no data" note.
//! Every series is a `<g class="series" data-series="NAME">` with a `<title>` child, and every
//! legend entry a `<g class="legend-entry" data-series="NAME">`, so that an HTML report can
//! toggle a series by name.
//!
//! ```
//! use ocp::plot::{Plot, Series};
//! let t: Vec<f64> = (0..=50).map(|i| i as f64 * 0.02).collect();
//! let plot = Plot {
//!     title: "Knee".into(),
//!     x_label: "time (s)".into(),
//!     y_label: "angle (deg)".into(),
//!     series: vec![Series::new("knee", t.clone(), t.iter().map(|t| 60.0 * t).collect())],
//!     markers: vec![(0.6, "swing".into())],
//!     y_range: None,
//! };
//! let svg = plot.to_svg();
//! assert!(svg.starts_with("<svg") && svg.contains("Knee"));
//! ```

use std::fmt::Write as _;

/// Width of one plot in SVG pixels.
pub const WIDTH: f64 = 800.0;
/// Height of one plot in SVG pixels.
pub const HEIGHT: f64 = 450.0;

/// Okabe–Ito colours (without yellow, which is unreadable on white).
const PALETTE: [&str; 7] = [
    "#0072B2", // blue
    "#D55E00", // vermillion
    "#009E73", // bluish green
    "#E69F00", // orange
    "#CC79A7", // reddish purple
    "#56B4E9", // sky blue
    "#000000", // black
];

/// Right edge of the plot area; the legend lives to its right.
const PLOT_RIGHT: f64 = 624.0;
/// Top edge of the plot area; title and marker labels live above it.
const PLOT_TOP: f64 = 62.0;
/// Bottom edge of the plot area; tick labels and the x label live below it.
const PLOT_BOTTOM: f64 = HEIGHT - 58.0;
/// Font sizes.
const TITLE_SIZE: f64 = 17.0;
const LABEL_SIZE: f64 = 13.0;
const TICK_SIZE: f64 = 12.0;
const MARKER_SIZE: f64 = 11.0;
const LEGEND_SIZE: f64 = 12.0;
/// Rough advance of one character, as a fraction of the font size (sans-serif).
const CHAR_WIDTH: f64 = 0.58;
/// Legend rows and the longest name shown in full.
const LEGEND_ROW: f64 = 20.0;
const LEGEND_MAX_CHARS: usize = 20;
/// Tick counts aimed at.
const X_TICKS: usize = 8;
const Y_TICKS: usize = 6;

/// One named line of a plot.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Name shown in the legend and carried by the `data-series` attribute.
    pub name: String,
    /// Abscissae (typically time). Points beyond the shorter of `x` and `y` are ignored.
    pub x: Vec<f64>,
    /// Ordinates. A non-finite value (NaN, ±∞) breaks the line.
    pub y: Vec<f64>,
    /// Draw the line dashed (for example a reference or measured trajectory).
    pub dashed: bool,
    /// Palette index; `None` = the series' position (so a pair of lines can share a colour).
    pub color: Option<usize>,
}

impl Series {
    /// A solid series.
    pub fn new(name: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Series {
            name: name.into(),
            x,
            y,
            dashed: false,
            color: None,
        }
    }
}

/// A line plot.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Plot {
    /// Title above the plot area.
    pub title: String,
    /// Label of the x axis with its unit, e.g. `"time (s)"`.
    pub x_label: String,
    /// Label of the y axis with its unit, e.g. `"angle (deg)"`.
    pub y_label: String,
    /// The lines, coloured in palette order.
    pub series: Vec<Series>,
    /// Vertical dashed lines at `x` labelled at the top (phase boundaries); the label is written
    /// to the right of its line, so it names the phase that starts there.
    pub markers: Vec<(f64, String)>,
    /// Fixed y range; `None` fits the data with a small margin.
    pub y_range: Option<(f64, f64)>,
}

/// The plot area in SVG pixels and the data ranges mapped onto it.
#[derive(Debug, Clone, Copy)]
struct Frame {
    left: f64,
    right: f64,
    top: f64,
    bottom: f64,
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
}

impl Frame {
    fn px(&self, x: f64) -> f64 {
        let p = self.left + (x - self.x0) / (self.x1 - self.x0) * (self.right - self.left);
        p.clamp(-1e5, 1e5)
    }
    fn py(&self, y: f64) -> f64 {
        let p = self.bottom - (y - self.y0) / (self.y1 - self.y0) * (self.bottom - self.top);
        p.clamp(-1e5, 1e5)
    }
}

/// Ticks of one axis with their labels.
struct Axis {
    ticks: Vec<(f64, String)>,
}

impl Plot {
    /// A plot with a title and axis labels and nothing in it yet.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Plot {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Plot::default()
        }
    }

    /// The plot as a standalone SVG document of [`WIDTH`] × [`HEIGHT`] pixels.
    pub fn to_svg(&self) -> String {
        let mut out = String::new();
        svg_open(&mut out, WIDTH, HEIGHT);
        self.render(&mut out, &clip_id(self, 0));
        out.push_str("</svg>\n");
        out
    }

    /// Finite (x, y) bounds over all series, `None` when there is no finite point.
    fn data_bounds(&self) -> Option<(f64, f64, f64, f64)> {
        let mut b: Option<(f64, f64, f64, f64)> = None;
        for s in &self.series {
            for (&x, &y) in s.x.iter().zip(&s.y) {
                if x.is_finite() && y.is_finite() {
                    b = Some(match b {
                        None => (x, x, y, y),
                        Some((a, c, d, e)) => (a.min(x), c.max(x), d.min(y), e.max(y)),
                    });
                }
            }
        }
        b
    }

    /// Plot area, ranges and tick labels; `None` when there is nothing to draw.
    fn layout(&self) -> Option<(Frame, Axis, Axis)> {
        let (xmin, xmax, ymin, ymax) = self.data_bounds()?;
        let (x0, x1) = widen_degenerate(xmin, xmax);
        let (y0, y1) = match self.y_range {
            Some((a, b)) if a.is_finite() && b.is_finite() => widen_degenerate(a.min(b), a.max(b)),
            _ => {
                let (lo, hi) = widen_degenerate(ymin, ymax);
                if ymax > ymin {
                    let m = 0.05 * (hi - lo);
                    (lo - m, hi + m)
                } else {
                    (lo, hi)
                }
            }
        };
        if !((x1 - x0).is_finite() && (y1 - y0).is_finite()) {
            return None;
        }
        let x_axis = axis(x0, x1, X_TICKS);
        let y_axis = axis(y0, y1, Y_TICKS);
        let widest = y_axis
            .ticks
            .iter()
            .map(|(_, l)| l.chars().count())
            .max()
            .unwrap_or(1) as f64;
        let left = (34.0 + widest * TICK_SIZE * CHAR_WIDTH + 10.0).max(70.0);
        let frame = Frame {
            left,
            right: PLOT_RIGHT,
            top: PLOT_TOP,
            bottom: PLOT_BOTTOM,
            x0,
            x1,
            y0,
            y1,
        };
        Some((frame, x_axis, y_axis))
    }

    /// Writes the plot's elements in its own 0..WIDTH × 0..HEIGHT coordinates.
    fn render(&self, out: &mut String, clip: &str) {
        let _ = writeln!(
            out,
            r##"<rect x="0" y="0" width="{}" height="{}" fill="#ffffff"/>"##,
            num(WIDTH),
            num(HEIGHT)
        );
        let layout = self.layout();
        let (left, right, top, bottom) = match &layout {
            Some((f, _, _)) => (f.left, f.right, f.top, f.bottom),
            None => (70.0, PLOT_RIGHT, PLOT_TOP, PLOT_BOTTOM),
        };
        let mid_x = 0.5 * (left + right);
        let mid_y = 0.5 * (top + bottom);

        if let Some((f, xa, ya)) = &layout {
            self.render_data(out, clip, f, xa, ya);
        } else {
            let _ = writeln!(
                out,
                r##"<text x="{}" y="{}" font-size="{}" fill="#888888" text-anchor="middle" font-style="italic">no data</text>"##,
                num(mid_x),
                num(mid_y),
                num(LABEL_SIZE + 1.0)
            );
        }
        // Frame on top of the lines.
        let _ = writeln!(
            out,
            r##"<rect x="{}" y="{}" width="{}" height="{}" fill="none" stroke="#444444" stroke-width="1"/>"##,
            num(left),
            num(top),
            num(right - left),
            num(bottom - top)
        );
        // Title and axis labels.
        let _ = writeln!(
            out,
            r##"<text x="{}" y="26" font-size="{}" font-weight="bold" fill="#222222" text-anchor="middle">{}</text>"##,
            num(mid_x),
            num(TITLE_SIZE),
            esc(&self.title)
        );
        let _ = writeln!(
            out,
            r##"<text x="{}" y="{}" font-size="{}" fill="#333333" text-anchor="middle">{}</text>"##,
            num(mid_x),
            num(HEIGHT - 14.0),
            num(LABEL_SIZE),
            esc(&self.x_label)
        );
        let _ = writeln!(
            out,
            r##"<text x="22" y="{y}" font-size="{}" fill="#333333" text-anchor="middle" transform="rotate(-90 22 {y})">{}</text>"##,
            num(LABEL_SIZE),
            esc(&self.y_label),
            y = num(mid_y)
        );
        self.render_legend(out, right, top, bottom);
    }

    /// Grid, ticks, markers and lines.
    fn render_data(&self, out: &mut String, clip: &str, f: &Frame, xa: &Axis, ya: &Axis) {
        let _ = writeln!(
            out,
            r#"<defs><clipPath id="{clip}"><rect x="{}" y="{}" width="{}" height="{}"/></clipPath></defs>"#,
            num(f.left),
            num(f.top),
            num(f.right - f.left),
            num(f.bottom - f.top)
        );
        // Grid lines and tick labels.
        out.push_str(r##"<g class="grid" stroke="#e6e6e6" stroke-width="1">"##);
        out.push('\n');
        for (x, _) in &xa.ticks {
            let p = num(f.px(*x));
            let _ = writeln!(
                out,
                r#"<line x1="{p}" y1="{}" x2="{p}" y2="{}"/>"#,
                num(f.top),
                num(f.bottom)
            );
        }
        for (y, _) in &ya.ticks {
            let p = num(f.py(*y));
            let _ = writeln!(
                out,
                r#"<line x1="{}" y1="{p}" x2="{}" y2="{p}"/>"#,
                num(f.left),
                num(f.right)
            );
        }
        out.push_str("</g>\n");
        if f.y0 < 0.0 && f.y1 > 0.0 {
            let p = num(f.py(0.0));
            let _ = writeln!(
                out,
                r##"<line class="zero" x1="{}" y1="{p}" x2="{}" y2="{p}" stroke="#b0b0b0" stroke-width="1"/>"##,
                num(f.left),
                num(f.right)
            );
        }
        out.push_str(r##"<g class="ticks" stroke="#444444" stroke-width="1">"##);
        out.push('\n');
        for (x, _) in &xa.ticks {
            let p = num(f.px(*x));
            let _ = writeln!(
                out,
                r#"<line x1="{p}" y1="{}" x2="{p}" y2="{}"/>"#,
                num(f.bottom),
                num(f.bottom + 5.0)
            );
        }
        for (y, _) in &ya.ticks {
            let p = num(f.py(*y));
            let _ = writeln!(
                out,
                r#"<line x1="{}" y1="{p}" x2="{}" y2="{p}"/>"#,
                num(f.left - 5.0),
                num(f.left)
            );
        }
        out.push_str("</g>\n");
        let _ = writeln!(
            out,
            r##"<g class="tick-labels" font-size="{}" fill="#333333">"##,
            num(TICK_SIZE)
        );
        for (x, l) in &xa.ticks {
            let _ = writeln!(
                out,
                r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
                num(f.px(*x)),
                num(f.bottom + 19.0),
                esc(l)
            );
        }
        for (y, l) in &ya.ticks {
            let _ = writeln!(
                out,
                r#"<text x="{}" y="{}" text-anchor="end">{}</text>"#,
                num(f.left - 8.0),
                num(f.py(*y) + 4.0),
                esc(l)
            );
        }
        out.push_str("</g>\n");

        // Phase markers: dashed lines, labels above the plot area (staggered when crowded).
        let mut markers: Vec<&(f64, String)> = self
            .markers
            .iter()
            .filter(|(x, _)| x.is_finite() && *x >= f.x0 && *x <= f.x1)
            .collect();
        markers.sort_by(|a, b| a.0.total_cmp(&b.0));
        if !markers.is_empty() {
            out.push_str(r#"<g class="markers">"#);
            out.push('\n');
            let mut last_end = [f64::NEG_INFINITY; 2];
            for (x, label) in markers {
                let p = f.px(*x);
                let _ = writeln!(
                    out,
                    r##"<line x1="{p}" y1="{}" x2="{p}" y2="{}" stroke="#777777" stroke-width="1.2" stroke-dasharray="5 4"/>"##,
                    num(f.top),
                    num(f.bottom),
                    p = num(p)
                );
                let w = text_width(label, MARKER_SIZE);
                let start = (p + 3.0).min(WIDTH - w - 2.0);
                // First row unless it would overlap the previous label there.
                let row = if start > last_end[0] + 4.0 || start <= last_end[1] + 4.0 {
                    0
                } else {
                    1
                };
                last_end[row] = start + w;
                let y = f.top - 6.0 - 12.0 * row as f64;
                let _ = writeln!(
                    out,
                    r##"<text x="{}" y="{}" font-size="{}" fill="#555555">{}</text>"##,
                    num(start),
                    num(y),
                    num(MARKER_SIZE),
                    esc(label)
                );
            }
            out.push_str("</g>\n");
        }

        // The lines.
        let _ = writeln!(out, r#"<g class="lines" clip-path="url(#{clip})">"#);
        for (i, s) in self.series.iter().enumerate() {
            let colour = PALETTE[s.color.unwrap_or(i) % PALETTE.len()];
            let dash = if s.dashed {
                r#" stroke-dasharray="7 4""#
            } else {
                ""
            };
            let _ = writeln!(
                out,
                r#"<g class="series" data-series="{name}"><title>{name}</title>"#,
                name = esc(&s.name)
            );
            for seg in segments(s) {
                if seg.len() == 1 {
                    let (x, y) = seg[0];
                    let _ = writeln!(
                        out,
                        r#"<circle cx="{}" cy="{}" r="2.5" fill="{colour}"/>"#,
                        num(f.px(x)),
                        num(f.py(y))
                    );
                    continue;
                }
                let mut pts = String::new();
                // the data values, for hover read-outs in the HTML report
                let mut data = String::new();
                for (j, (x, y)) in seg.iter().enumerate() {
                    if j > 0 {
                        pts.push(' ');
                        data.push(' ');
                    }
                    let _ = write!(pts, "{},{}", num(f.px(*x)), num(f.py(*y)));
                    let _ = write!(data, "{x:.6e},{y:.6e}");
                }
                let _ = writeln!(
                    out,
                    r#"<polyline points="{pts}" data-xy="{data}" fill="none" stroke="{colour}" stroke-width="2" stroke-linejoin="round" stroke-linecap="round"{dash}/>"#
                );
            }
            out.push_str("</g>\n");
        }
        out.push_str("</g>\n");
    }

    /// Legend to the right of the plot area.
    fn render_legend(&self, out: &mut String, right: f64, top: f64, bottom: f64) {
        if self.series.is_empty() {
            return;
        }
        let rows = ((bottom - top) / LEGEND_ROW).floor().max(1.0) as usize;
        let shown = if self.series.len() > rows {
            rows - 1
        } else {
            self.series.len()
        };
        let x = right + 14.0;
        let _ = writeln!(
            out,
            r##"<g class="legend" font-size="{}" fill="#222222">"##,
            num(LEGEND_SIZE)
        );
        for (i, s) in self.series.iter().take(shown).enumerate() {
            let colour = PALETTE[s.color.unwrap_or(i) % PALETTE.len()];
            let y = top + 10.0 + LEGEND_ROW * i as f64;
            let dash = if s.dashed {
                r#" stroke-dasharray="7 4""#
            } else {
                ""
            };
            let name: String = if s.name.chars().count() > LEGEND_MAX_CHARS {
                let mut n: String = s.name.chars().take(LEGEND_MAX_CHARS - 1).collect();
                n.push('…');
                n
            } else {
                s.name.clone()
            };
            let _ = writeln!(
                out,
                r#"<g class="legend-entry" data-series="{full}"><title>{full}</title><line x1="{}" y1="{y}" x2="{}" y2="{y}" stroke="{colour}" stroke-width="2.5"{dash}/><text x="{}" y="{}">{}</text></g>"#,
                num(x),
                num(x + 26.0),
                num(x + 33.0),
                num(y + 4.0),
                esc(&name),
                full = esc(&s.name),
                y = num(y)
            );
        }
        if shown < self.series.len() {
            let _ = writeln!(
                out,
                r##"<text x="{}" y="{}" fill="#666666">+{} more</text>"##,
                num(x + 33.0),
                num(top + 14.0 + LEGEND_ROW * shown as f64),
                self.series.len() - shown
            );
        }
        out.push_str("</g>\n");
    }
}

/// A grid of plots in one SVG (rows × `columns`, `columns` clamped to 1 or 2), for a one-file
/// overview. Plots fill the grid row by row; every cell is [`WIDTH`] × [`HEIGHT`].
pub fn panel_svg(plots: &[Plot], columns: usize) -> String {
    let columns = columns.clamp(1, 2).min(plots.len().max(1));
    let rows = plots.len().div_ceil(columns).max(1);
    let (w, h) = (WIDTH * columns as f64, HEIGHT * rows as f64);
    let mut out = String::new();
    svg_open(&mut out, w, h);
    if plots.is_empty() {
        let _ = writeln!(
            out,
            r##"<rect x="0" y="0" width="{}" height="{}" fill="#ffffff"/><text x="{}" y="{}" font-size="{}" fill="#888888" text-anchor="middle" font-style="italic">no plots</text>"##,
            num(w),
            num(h),
            num(w / 2.0),
            num(h / 2.0),
            num(LABEL_SIZE + 1.0)
        );
    }
    for (i, p) in plots.iter().enumerate() {
        let (r, c) = (i / columns, i % columns);
        let _ = writeln!(
            out,
            r#"<g class="panel" transform="translate({} {})">"#,
            num(WIDTH * c as f64),
            num(HEIGHT * r as f64)
        );
        p.render(&mut out, &clip_id(p, i));
        out.push_str("</g>\n");
    }
    out.push_str("</svg>\n");
    out
}

/// "Nice" tick positions covering `[lo, hi]` with about `target` ticks, spaced by 1, 2 or 5 ×
/// 10^k. The first tick is ≤ `lo` and the last ≥ `hi`, so the ticks may extend up to one step
/// beyond the range. The step is the one whose tick count is closest to `target` (ties go to
/// the finer step): `0..1` gives `0, 0.2, …, 1` and `0..7` gives `0, 2, 4, 6, 8` for a
/// target of 5. The bounds may come in either order; a degenerate range (`hi == lo`) is widened
/// around its value (by ±10 %, or ±1 around 0). Non-finite bounds give no ticks.
///
/// Tick values are computed as integer multiples of the step divided by a power of ten, so
/// they print cleanly (`0.3`, not `0.30000000000000004`).
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    match nice_step(lo, hi, target) {
        Some(t) => (0..=t.n).map(|i| t.value(t.k0 + i as f64)).collect(),
        None => Vec::new(),
    }
}

/// A tick sequence: values `(k0 + i) · m · 10^e` for `i` in `0..=n`.
#[derive(Debug, Clone, Copy)]
struct TickStep {
    m: f64,
    e: i32,
    k0: f64,
    n: usize,
}

impl TickStep {
    fn value(&self, k: f64) -> f64 {
        if self.e >= 0 {
            k * self.m * 10f64.powi(self.e)
        } else {
            // Division by an exact power of ten rounds correctly: 3/10 == 0.3.
            k * self.m / 10f64.powi(-self.e)
        }
    }
    fn step(&self) -> f64 {
        self.value(1.0)
    }
}

fn nice_step(lo: f64, hi: f64, target: usize) -> Option<TickStep> {
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    let (lo, hi) = widen_degenerate(lo.min(hi), lo.max(hi));
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return None;
    }
    let t = target.max(2) as f64;
    let e0 = (span / t).log10().floor() as i32;
    let mut best: Option<(f64, TickStep)> = None;
    for e in e0 - 1..=e0 + 1 {
        for m in [1.0, 2.0, 5.0] {
            let cand = TickStep {
                m,
                e,
                k0: 0.0,
                n: 0,
            };
            let s = cand.step();
            if !(s.is_finite() && s > 0.0) {
                continue;
            }
            let k0 = (lo / s + 1e-9).floor();
            let k1 = (hi / s - 1e-9).ceil().max(k0 + 1.0);
            let count = k1 - k0 + 1.0;
            if !count.is_finite() || count > 1e6 {
                continue;
            }
            let score = (count - t).abs();
            if best.is_none_or(|(b, _)| score < b) {
                best = Some((
                    score,
                    TickStep {
                        m,
                        e,
                        k0,
                        n: (k1 - k0) as usize,
                    },
                ));
            }
        }
    }
    best.map(|(_, t)| t)
}

/// Widens an empty or nearly empty range around its centre.
fn widen_degenerate(lo: f64, hi: f64) -> (f64, f64) {
    if hi - lo > lo.abs().max(hi.abs()) * 1e-12 {
        return (lo, hi);
    }
    let c = 0.5 * (lo + hi);
    let d = if c == 0.0 { 1.0 } else { 0.1 * c.abs() };
    (c - d, c + d)
}

/// Ticks inside `[lo, hi]` with labels formatted to the step's precision.
fn axis(lo: f64, hi: f64, target: usize) -> Axis {
    let Some(t) = nice_step(lo, hi, target) else {
        return Axis { ticks: Vec::new() };
    };
    let step = t.step();
    let eps = 1e-9 * (hi - lo);
    let values: Vec<f64> = (0..=t.n)
        .map(|i| t.value(t.k0 + i as f64))
        .filter(|v| *v >= lo - eps && *v <= hi + eps)
        .collect();
    let max_abs = values.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let ticks = values
        .into_iter()
        .map(|v| (v, format_tick(v, step, t.e, max_abs)))
        .collect();
    Axis { ticks }
}

/// Compact tick label: fixed notation with the step's decimals, or scientific notation when
/// the magnitudes are very large or very small.
fn format_tick(v: f64, step: f64, e: i32, max_abs: f64) -> String {
    if v.abs() < step * 1e-6 {
        return "0".to_string();
    }
    if !(1e-3..1e6).contains(&max_abs) {
        let digits = (max_abs.log10().floor() as i32 - e).clamp(0, 8) as usize;
        let s = format!("{v:.digits$e}");
        // Drop trailing zeros of the mantissa: 1.50e6 -> 1.5e6.
        if let Some((mant, exp)) = s.split_once('e') {
            let mant = if mant.contains('.') {
                mant.trim_end_matches('0').trim_end_matches('.')
            } else {
                mant
            };
            return format!("{mant}e{exp}");
        }
        return s;
    }
    let decimals = (-e).clamp(0, 15) as usize;
    format!("{v:.decimals$}")
}

/// Runs of consecutive finite points of a series.
fn segments(s: &Series) -> Vec<Vec<(f64, f64)>> {
    let mut segs = Vec::new();
    let mut cur = Vec::new();
    for (&x, &y) in s.x.iter().zip(&s.y) {
        if x.is_finite() && y.is_finite() {
            cur.push((x, y));
        } else if !cur.is_empty() {
            segs.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        segs.push(cur);
    }
    segs
}

fn svg_open(out: &mut String, w: f64, h: f64) {
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif">"#,
        w = num(w),
        h = num(h)
    );
}

/// A clip-path id unique to the plot's content and position (FNV-1a of its texts), so that
/// several SVGs inlined into one HTML page do not share ids by accident.
fn clip_id(p: &Plot, index: usize) -> String {
    let mut h: u64 = 0xcbf29ce484222325;
    let mut eat = |s: &str| {
        for b in s.bytes().chain([0xff]) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x100000001b3);
        }
    };
    eat(&p.title);
    eat(&p.x_label);
    eat(&p.y_label);
    for s in &p.series {
        eat(&s.name);
    }
    format!("ocp-clip-{h:016x}-{index}")
}

/// Estimated width of a text in pixels.
fn text_width(s: &str, size: f64) -> f64 {
    s.chars().count() as f64 * size * CHAR_WIDTH
}

/// A coordinate with at most two decimals, without trailing zeros.
fn num(v: f64) -> String {
    let s = format!("{v:.2}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" {
        "0".to_string()
    } else {
        s
    }
}

/// Escapes XML special characters and drops characters XML 1.0 forbids (for SVG and HTML).
pub(crate) fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' | '\n' | '\r' => out.push(' '),
            c if (c as u32) < 0x20 || c == '\u{fffe}' || c == '\u{ffff}' => {}
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Checks that `s` is well-formed XML as far as these SVGs go: one root element, balanced
    /// tags, quoted attributes without `<`, only known entities, no stray `<` or `&`.
    fn check_xml(s: &str) -> Result<(), String> {
        let b = s.as_bytes();
        let mut stack: Vec<String> = Vec::new();
        let mut roots = 0;
        let mut i = 0;
        let check_text = |t: &str| -> Result<(), String> {
            let mut rest = t;
            while let Some(p) = rest.find('&') {
                rest = &rest[p..];
                let end = rest.find(';').ok_or(format!("bad entity in {t:?}"))?;
                let ent = &rest[1..end];
                let ok = matches!(ent, "amp" | "lt" | "gt" | "quot" | "apos")
                    || (ent.starts_with('#') && ent.len() > 1);
                if !ok {
                    return Err(format!("unknown entity &{ent}; in {t:?}"));
                }
                rest = &rest[end..];
            }
            if t.contains('>') {
                return Err(format!("raw > in text {t:?}"));
            }
            Ok(())
        };
        while i < b.len() {
            if b[i] != b'<' {
                let next = s[i..].find('<').map_or(s.len(), |p| i + p);
                let text = &s[i..next];
                if stack.is_empty() && !text.trim().is_empty() {
                    return Err(format!("text outside root: {text:?}"));
                }
                check_text(text)?;
                i = next;
                continue;
            }
            if s[i..].starts_with("<!--") {
                i += s[i..].find("-->").ok_or("open comment")? + 3;
                continue;
            }
            if s[i..].starts_with("<?") {
                i += s[i..].find("?>").ok_or("open PI")? + 2;
                continue;
            }
            // Find the closing '>' outside quotes.
            let mut j = i + 1;
            let mut quote = None;
            while j < b.len() {
                match (quote, b[j]) {
                    (None, b'"') | (None, b'\'') => quote = Some(b[j]),
                    (Some(q), c) if c == q => quote = None,
                    (Some(_), b'<') => return Err(format!("< in attribute at {i}")),
                    (None, b'<') => return Err(format!("< inside tag at {i}")),
                    (None, b'>') => break,
                    _ => {}
                }
                j += 1;
            }
            if j >= b.len() {
                return Err(format!("unterminated tag at {i}"));
            }
            let inner = &s[i + 1..j];
            i = j + 1;
            if let Some(name) = inner.strip_prefix('/') {
                let name = name.trim();
                match stack.pop() {
                    Some(open) if open == name => {}
                    other => return Err(format!("</{name}> closes {other:?}")),
                }
                continue;
            }
            let self_closing = inner.ends_with('/');
            let body = inner.trim_end_matches('/');
            let name: String = body.chars().take_while(|c| !c.is_whitespace()).collect();
            if name.is_empty() || !name.chars().all(|c| c.is_alphanumeric() || c == '-') {
                return Err(format!("bad tag name {name:?}"));
            }
            // Attributes: name="value" pairs.
            let mut attrs = body[name.len()..].trim();
            while !attrs.is_empty() {
                let eq = attrs
                    .find('=')
                    .ok_or(format!("attribute without = in {inner}"))?;
                let an = attrs[..eq].trim();
                if an.is_empty() || an.contains(char::is_whitespace) {
                    return Err(format!("bad attribute name {an:?}"));
                }
                let rest = attrs[eq + 1..].trim_start();
                let q = rest.chars().next().ok_or("missing value")?;
                if q != '"' && q != '\'' {
                    return Err(format!("unquoted attribute {an}"));
                }
                let end = rest[1..].find(q).ok_or("unterminated value")? + 1;
                check_text(&rest[1..end])?;
                attrs = rest[end + 1..].trim_start();
            }
            if stack.is_empty() {
                roots += 1;
            }
            if !self_closing {
                stack.push(name);
            }
        }
        if !stack.is_empty() {
            return Err(format!("unclosed {stack:?}"));
        }
        if roots != 1 {
            return Err(format!("{roots} root elements"));
        }
        Ok(())
    }

    fn assert_xml(s: &str) {
        if let Err(e) = check_xml(s) {
            panic!("not well-formed: {e}\n{s}");
        }
    }

    fn assert_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
        let t = nice_ticks(lo, hi, target);
        assert!(t.len() >= 2, "{lo}..{hi}: {t:?}");
        assert!(t.windows(2).all(|w| w[1] > w[0]), "not increasing: {t:?}");
        let (a, b) = (lo.min(hi), lo.max(hi));
        let tol = 1e-9 * (t[t.len() - 1] - t[0]);
        assert!(
            t[0] <= a + tol && t[t.len() - 1] >= b - tol,
            "{a}..{b}: {t:?}"
        );
        // With steps of 1, 2 and 5 × 10^k neighbouring counts differ by up to 2.5×, so the
        // tolerance grows with the target.
        let slack = 3.max(target * 2 / 5);
        assert!(
            t.len() + slack >= target && t.len() <= target + slack,
            "{} ticks for target {target}: {t:?}",
            t.len()
        );
        // Equally spaced.
        let step = t[1] - t[0];
        assert!(t
            .windows(2)
            .all(|w| ((w[1] - w[0]) - step).abs() <= 1e-9 * step));
        t
    }

    #[test]
    fn nice_ticks_known_cases() {
        assert_eq!(
            assert_ticks(0.0, 1.0, 5),
            vec![0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
        );
        assert_eq!(assert_ticks(0.0, 7.0, 5), vec![0.0, 2.0, 4.0, 6.0, 8.0]);
        assert_eq!(
            assert_ticks(0.0, 10.0, 5),
            vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]
        );
        assert_eq!(
            assert_ticks(-1.0, -0.1, 5),
            vec![-1.0, -0.8, -0.6, -0.4, -0.2, 0.0]
        );
        assert_eq!(
            assert_ticks(-30.0, 90.0, 6),
            vec![-40.0, -20.0, 0.0, 20.0, 40.0, 60.0, 80.0, 100.0]
        );
        // Reversed bounds are the same range.
        assert_eq!(nice_ticks(1.0, 0.0, 5), nice_ticks(0.0, 1.0, 5));
        // Clean decimals.
        let t = assert_ticks(0.1, 0.7, 6);
        assert_eq!(t, vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7]);
    }

    #[test]
    fn nice_ticks_edge_cases() {
        // Tiny range.
        let t = assert_ticks(1.0, 1.0 + 1e-9, 5);
        assert!((t[1] - t[0] - 2e-10).abs() < 1e-15, "{t:?}");
        let t = assert_ticks(0.0, 3e-9, 5);
        assert!(t.iter().all(|v| v.abs() < 1e-8));
        // Huge range.
        assert_ticks(-2e12, 5e12, 6);
        // Degenerate ranges are widened around the value.
        let t = assert_ticks(5.0, 5.0, 5);
        assert!(t[0] < 5.0 && t[t.len() - 1] > 5.0);
        let t = assert_ticks(0.0, 0.0, 5);
        assert!(t[0] <= -1.0 && t[t.len() - 1] >= 1.0);
        assert_ticks(-3.0, -3.0, 5);
        // Many targets.
        for target in [2, 3, 4, 8, 10, 20] {
            assert_ticks(0.0, 1.0, target);
            assert_ticks(-13.7, 241.0, target);
        }
        assert!(nice_ticks(f64::NAN, 1.0, 5).is_empty());
        assert!(nice_ticks(0.0, f64::INFINITY, 5).is_empty());
        assert!(!nice_ticks(0.0, 1.0, 0).is_empty());
    }

    #[test]
    fn tick_labels_are_compact() {
        let labels = |lo, hi, n| -> Vec<String> {
            axis(lo, hi, n).ticks.into_iter().map(|(_, l)| l).collect()
        };
        assert_eq!(
            labels(0.0, 1.0, 5),
            ["0", "0.2", "0.4", "0.6", "0.8", "1.0"]
        );
        assert_eq!(
            labels(0.1, 0.7, 6),
            ["0.1", "0.2", "0.3", "0.4", "0.5", "0.6", "0.7"]
        );
        assert_eq!(labels(-20.0, 20.0, 5), ["-20", "-10", "0", "10", "20"]);
        assert_eq!(labels(0.0, 4e7, 5), ["0", "1e7", "2e7", "3e7", "4e7"]);
        assert_eq!(
            labels(0.0, 5e-5, 6),
            ["0", "1e-5", "2e-5", "3e-5", "4e-5", "5e-5"]
        );
        assert_eq!(labels(0.0, 1.5e6, 4), ["0", "5e5", "1e6", "1.5e6"]);
        assert!(labels(1.0, 1.0 + 1e-9, 5)
            .iter()
            .all(|l| !l.contains("0000000000000")));
    }

    fn example_plot() -> Plot {
        let t: Vec<f64> = (0..=100).map(|i| i as f64 * 0.012).collect();
        let hip: Vec<f64> = t
            .iter()
            .map(|t| 25.0 * (2.0 * std::f64::consts::PI * t / 1.2).cos() + 5.0)
            .collect();
        let mut knee: Vec<f64> = t
            .iter()
            .map(|t| 30.0 - 28.0 * (2.0 * std::f64::consts::PI * (t / 1.2 + 0.1)).cos())
            .collect();
        let measured: Vec<f64> = knee.iter().map(|k| k * 0.95 + 2.0).collect();
        for k in &mut knee[40..45] {
            *k = f64::NAN;
        }
        Plot {
            title: "Gait cycle: joint angles".into(),
            x_label: "time (s)".into(),
            y_label: "angle (deg)".into(),
            series: vec![
                Series::new("hip flexion", t.clone(), hip),
                Series::new("knee flexion", t.clone(), knee),
                Series {
                    name: "knee (measured)".into(),
                    x: t,
                    y: measured,
                    dashed: true,
                    color: None,
                },
            ],
            markers: vec![
                (0.0, "stance".into()),
                (0.72, "swing".into()),
                (0.76, "late swing".into()),
            ],
            y_range: None,
        }
    }

    /// Points of every polyline of the series called `name`, in SVG pixels.
    fn polylines(svg: &str, name: &str) -> Vec<Vec<(f64, f64)>> {
        let open = format!(r#"<g class="series" data-series="{name}">"#);
        let start = svg.find(&open).expect("series group") + open.len();
        let end = start + svg[start..].find("</g>").unwrap();
        let group = &svg[start..end];
        group
            .split("<polyline points=\"")
            .skip(1)
            .map(|p| {
                let pts = &p[..p.find('"').unwrap()];
                pts.split(' ')
                    .map(|xy| {
                        let (x, y) = xy.split_once(',').unwrap();
                        (x.parse().unwrap(), y.parse().unwrap())
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn svg_is_well_formed_and_complete() {
        let p = example_plot();
        let svg = p.to_svg();
        assert_xml(&svg);
        assert!(svg.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\""));
        assert!(svg.contains("viewBox=\"0 0 800 450\""));
        assert!(svg.contains("font-family=\"sans-serif\""));
        for s in [
            "Gait cycle: joint angles",
            "time (s)",
            "angle (deg)",
            ">hip flexion</text>",
            ">knee flexion</text>",
            ">knee (measured)</text>",
            ">stance</text>",
            ">swing</text>",
            ">late swing</text>",
            "data-series=\"knee (measured)\"",
            "stroke-dasharray=\"7 4\"",
        ] {
            assert!(svg.contains(s), "missing {s}");
        }
        // Palette colours differ per series.
        assert!(svg.contains(PALETTE[0]) && svg.contains(PALETTE[1]) && svg.contains(PALETTE[2]));
        // Deterministic.
        assert_eq!(svg, p.to_svg());
    }

    #[test]
    fn corners_map_to_plot_area_corners() {
        let p = Plot {
            title: "corners".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![Series::new("s", vec![2.0, 3.0, 5.0], vec![-1.0, 4.0, 3.0])],
            markers: vec![],
            y_range: Some((-1.0, 4.0)),
        };
        let (f, _, _) = p.layout().unwrap();
        let lines = polylines(&p.to_svg(), "s");
        assert_eq!(lines.len(), 1);
        let pts = &lines[0];
        assert_eq!(pts.len(), 3);
        let close = |a: f64, b: f64| (a - b).abs() < 0.011;
        // (x_min, y_min) at the bottom left.
        assert!(
            close(pts[0].0, f.left) && close(pts[0].1, f.bottom),
            "{pts:?} {f:?}"
        );
        // (x_max, ·) at the right edge; (·, y_max) at the top.
        assert!(close(pts[2].0, f.right), "{pts:?}");
        assert!(close(pts[1].1, f.top), "{pts:?}");
        assert!(f.left < f.right && f.top < f.bottom);
        // The frame rectangle is emitted at these coordinates.
        let frame = format!(
            r#"<rect x="{}" y="{}" width="{}" height="{}" fill="none""#,
            num(f.left),
            num(f.top),
            num(f.right - f.left),
            num(f.bottom - f.top)
        );
        assert!(p.to_svg().contains(&frame));

        // Automatic range: every point strictly inside the plot area (margin).
        let auto = Plot {
            y_range: None,
            ..p.clone()
        };
        let (f, _, _) = auto.layout().unwrap();
        let pts = &polylines(&auto.to_svg(), "s")[0];
        assert!(close(pts[0].0, f.left) && close(pts[2].0, f.right));
        assert!(pts
            .iter()
            .all(|&(_, y)| y > f.top + 1.0 && y < f.bottom - 1.0));
    }

    #[test]
    fn nan_splits_a_series() {
        let p = Plot {
            series: vec![
                Series::new(
                    "gap",
                    vec![0.0, 1.0, 2.0, 3.0, 4.0],
                    vec![1.0, 2.0, f64::NAN, 3.0, 4.0],
                ),
                Series::new("whole", vec![0.0, 1.0, 2.0], vec![1.0, 0.0, 1.0]),
            ],
            ..Plot::new("nan", "x", "y")
        };
        let svg = p.to_svg();
        assert_xml(&svg);
        let gap = polylines(&svg, "gap");
        assert_eq!(gap.len(), 2, "{svg}");
        assert_eq!((gap[0].len(), gap[1].len()), (2, 2));
        assert_eq!(polylines(&svg, "whole").len(), 1);
        assert!(!svg.contains("NaN") && !svg.contains("inf"));
        // An isolated point becomes a dot.
        let p = Plot {
            series: vec![Series::new(
                "dot",
                vec![0.0, 1.0, 2.0],
                vec![f64::NAN, 2.0, f64::NAN],
            )],
            ..Plot::new("dot", "x", "y")
        };
        let svg = p.to_svg();
        assert_xml(&svg);
        assert!(svg.contains("<circle"));
    }

    #[test]
    fn empty_and_degenerate_data() {
        let cases = [
            vec![],
            vec![Series::new("empty", vec![], vec![])],
            vec![Series::new("nan", vec![0.0, 1.0], vec![f64::NAN, f64::NAN])],
        ];
        for series in cases {
            let p = Plot {
                series,
                markers: vec![(0.5, "phase".into())],
                y_range: Some((0.0, 1.0)),
                ..Plot::new("Empty title", "time (s)", "force (N)")
            };
            let svg = p.to_svg();
            assert_xml(&svg);
            assert!(svg.contains("Empty title") && svg.contains("no data"));
            assert!(svg.contains("time (s)") && svg.contains("force (N)"));
        }
        // Constant series, single point, reversed or degenerate fixed range.
        for (x, y, range) in [
            (vec![0.0, 1.0, 2.0], vec![3.0, 3.0, 3.0], None),
            (vec![0.0, 1.0], vec![0.0, 0.0], None),
            (vec![1.0], vec![1.0], None),
            (vec![0.0, 1.0], vec![0.0, 1.0], Some((1.0, 0.0))),
            (vec![0.0, 1.0], vec![0.0, 1.0], Some((2.0, 2.0))),
            (vec![0.0, 1.0], vec![0.0, 1.0], Some((f64::NAN, 2.0))),
        ] {
            let p = Plot {
                series: vec![Series::new("c", x, y)],
                y_range: range,
                ..Plot::new("constant", "x", "y")
            };
            let svg = p.to_svg();
            assert_xml(&svg);
            assert!(!svg.contains("no data"));
            let (f, _, ya) = p.layout().unwrap();
            assert!(f.y1 > f.y0 && f.x1 > f.x0);
            assert!(ya.ticks.len() >= 2, "{:?}", ya.ticks.len());
        }
    }

    #[test]
    fn text_is_escaped() {
        let p = Plot {
            series: vec![Series::new("a<b & \"c\"", vec![0.0, 1.0], vec![0.0, 1.0])],
            markers: vec![(0.5, "<phase>".into())],
            ..Plot::new("x <&> y", "t 'q'", "y\u{1}")
        };
        let svg = p.to_svg();
        assert_xml(&svg);
        assert!(svg.contains("x &lt;&amp;&gt; y"));
        assert!(svg.contains("a&lt;b &amp; &quot;c&quot;"));
        assert!(svg.contains("&lt;phase&gt;"));
        assert!(!svg.contains("<&>") && !svg.contains("\u{1}"));
        // The checker itself rejects the unescaped forms.
        assert!(check_xml("<svg><text>x <&> y</text></svg>").is_err());
        assert!(check_xml("<svg><g></svg>").is_err());
        assert!(check_xml("<svg a=\"<\"/>").is_err());
        assert!(check_xml("<svg/><svg/>").is_err());
        assert!(check_xml("<svg><g/><text>a &amp; b</text></svg>").is_ok());
    }

    #[test]
    fn long_legends_are_truncated() {
        let series = (0..30)
            .map(|i| {
                Series::new(
                    format!("a very long series name number {i}"),
                    vec![0.0, 1.0],
                    vec![0.0, i as f64],
                )
            })
            .collect();
        let p = Plot {
            series,
            ..Plot::new("many", "x", "y")
        };
        let svg = p.to_svg();
        assert_xml(&svg);
        assert!(svg.contains("more</text>"));
        assert!(svg.contains('…'));
        // Every series is still drawn and toggleable.
        assert_eq!(svg.matches(r#"<g class="series""#).count(), 30);
    }

    #[test]
    fn panel_has_all_plots() {
        let mut a = example_plot();
        a.title = "first".into();
        let mut b = example_plot();
        b.title = "second".into();
        b.series.truncate(1);
        let c = Plot::new("third", "time (s)", "torque (N m)");
        let svg = panel_svg(&[a, b, c], 2);
        assert_xml(&svg);
        for t in ["first", "second", "third"] {
            assert!(svg.contains(&format!(">{t}</text>")), "missing {t}");
        }
        assert!(svg.contains("viewBox=\"0 0 1600 900\""));
        assert_eq!(svg.matches("<g class=\"panel\"").count(), 3);
        // Clip ids are unique within the panel.
        let ids: Vec<&str> = svg
            .split("<clipPath id=\"")
            .skip(1)
            .map(|s| &s[..s.find('"').unwrap()])
            .collect();
        let mut unique = ids.clone();
        unique.dedup();
        assert_eq!(ids.len(), 2);
        assert_eq!(unique.len(), ids.len());
        assert_xml(&panel_svg(&[], 2));
        assert!(panel_svg(&[Plot::new("one", "x", "y")], 2).contains("viewBox=\"0 0 800 450\""));
    }

    /// Writes an example to /tmp and, when `rsvg-convert` or ImageMagick is available, a PNG.
    #[test]
    fn render_example() {
        let svg = example_plot().to_svg();
        if std::fs::write("/tmp/plot_example.svg", &svg).is_err() {
            return;
        }
        let mut b = example_plot();
        b.title = "Constant & empty".into();
        b.series = vec![Series::new("flat", vec![0.0, 1.0], vec![2.0, 2.0])];
        b.markers.clear();
        let c = Plot::new("No data yet", "time (s)", "torque (N m)");
        let mut d = example_plot();
        d.title = "Fixed range".into();
        d.y_range = Some((-10.0, 40.0));
        let t: Vec<f64> = (0..=40).map(|i| i as f64 * 250.0).collect();
        let e = Plot {
            series: vec![Series::new(
                "tiny wiggle",
                t.clone(),
                t.iter().map(|t| 1.0 + 1e-9 * (t / 2000.0).sin()).collect(),
            )],
            ..Plot::new("Tiny range, long labels", "time (ms)", "ratio (-)")
        };
        let panel = panel_svg(&[example_plot(), b, c, d, e], 2);
        let _ = std::fs::write("/tmp/plot_panel.svg", panel);
        for (src, dst) in [
            ("/tmp/plot_example.svg", "/tmp/plot_example.png"),
            ("/tmp/plot_panel.svg", "/tmp/plot_panel.png"),
        ] {
            let ok = std::process::Command::new("rsvg-convert")
                .args(["-o", dst, src])
                .status()
                .is_ok_and(|s| s.success());
            if !ok {
                let _ = std::process::Command::new("convert")
                    .args([src, dst])
                    .status();
            }
        }
    }
}
