//! The HTML report of a sweep, `DIR/report.html`: counts, the objective plot, a table of the
//! points with links to their own reports, and the states of the converged points overlaid,
//! behind the same menu as a solve's report (whose style, script and menu it uses).

use super::{summary_svg, PointResult, Summary};
use crate::plot::{esc, Plot, Series};
use crate::report::{plots_and_end, STYLE};
use crate::solution::{atomic_write, Solution};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The label of a sweep point: its settings as typed (degrees where given in degrees).
fn point_label(s: &Summary, p: &PointResult) -> String {
    s.settings
        .iter()
        .map(|set| {
            let v = p.settings.get(&set.path).copied().unwrap_or(f64::NAN);
            if set.deg {
                format!("{}={:.4}°", set.path, v.to_degrees())
            } else {
                format!("{}={v}", set.path)
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Most points whose trajectories a sweep report overlays.
pub const SWEEP_OVERLAY_POINTS: usize = 24;

/// The report of a sweep in `dir`: counts, the objective plot, a table of the points with
/// links to their own reports, and the states of the converged points overlaid (up to
/// [`SWEEP_OVERLAY_POINTS`]), behind the same menu as a solve's report.
pub fn render_sweep(s: &Summary, dir: &Path) -> String {
    let mut h = String::new();
    let ok = s.failed == 0 && !s.interrupted;
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{name}: ocp sweep report</title><style>{STYLE}</style></head><body>\n<h1>Sweep of {name}</h1>\n<p><span class=\"{cls}\">{conv} of {n} points converged</span>{fail}{intr}; settings: {sets}.</p>\n",
        name = esc(&s.problem),
        cls = if ok { "status-ok" } else { "status-bad" },
        conv = s.converged,
        n = s.points.len(),
        fail = if s.failed > 0 { format!(", {} failed", s.failed) } else { String::new() },
        intr = if s.interrupted { " (interrupted)" } else { "" },
        sets = esc(&s.settings.iter().map(|x| x.arg()).collect::<Vec<_>>().join("; ")),
    );
    points_table(&mut h, s, dir);
    // plots: the objective, then the states of the converged points
    let mut plots: Vec<(String, String, String)> = vec![(
        "objective".into(),
        "Objective over the sweep".into(),
        summary_svg(s),
    )];
    plots.extend(state_overlays(s, dir));
    plots_and_end(&mut h, &plots);
    h
}

/// The table of the points: their settings, status, objective, iterations, time and a link to
/// their own report where `dir` has one.
fn points_table(h: &mut String, s: &Summary, dir: &Path) {
    h.push_str("<table id=\"sweep-table\"><tr><th>point</th>");
    for set in &s.settings {
        let _ = write!(h, "<th>{}</th>", esc(&set.axis_label()));
    }
    h.push_str("<th class=\"l\">status</th><th>objective</th><th>iterations</th><th>time (s)</th><th class=\"l\">report</th></tr>\n");
    for p in &s.points {
        let _ = write!(h, "<tr><td>{}</td>", p.index);
        for set in &s.settings {
            let v = p.settings.get(&set.path).copied().unwrap_or(f64::NAN);
            let v = if set.deg { v.to_degrees() } else { v };
            let _ = write!(h, "<td>{v:.6}</td>");
        }
        let rel = format!("points/{}/report.html", p.index);
        let link = if dir.join(&rel).exists() {
            format!("<a href=\"{rel}\">open</a>")
        } else {
            "-".into()
        };
        let _ = writeln!(
            h,
            "<td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{:.3}</td><td class=\"l\">{link}</td></tr>",
            esc(&p.status),
            p.objective.map(|o| format!("{o:.8}")).unwrap_or_else(|| "-".into()),
            p.iterations,
            p.time_s
        );
    }
    h.push_str("</table>\n");
}

/// One plot (name, title, SVG) per state, with that state of every converged point whose
/// solution `dir` holds (up to [`SWEEP_OVERLAY_POINTS`]), in degrees for the angles of a model.
fn state_overlays(s: &Summary, dir: &Path) -> Vec<(String, String, String)> {
    let mut sols: Vec<(String, Solution)> = Vec::new();
    for p in s.points.iter().filter(|p| p.converged) {
        if sols.len() == SWEEP_OVERLAY_POINTS {
            break;
        }
        if let Ok(sol) = Solution::read(&dir.join("points").join(p.index.to_string())) {
            sols.push((point_label(s, p), sol));
        }
    }
    let mut names: Vec<String> = Vec::new();
    for (_, sol) in &sols {
        for ph in &sol.phases {
            for n in &ph.state_names {
                if !names.contains(n) {
                    names.push(n.clone());
                }
            }
        }
    }
    let mut plots = Vec::new();
    for n in &names {
        let angle = n.starts_with('q') && sols.iter().any(|(_, x)| !x.phases[0].outputs.is_empty());
        let series: Vec<Series> = sols
            .iter()
            .enumerate()
            .map(|(k, (label, sol))| {
                let (mut x, mut y) = (Vec::new(), Vec::new());
                for ph in &sol.phases {
                    if let Some(i) = ph.state_names.iter().position(|m| m == n) {
                        x.extend_from_slice(&ph.time);
                        y.extend(
                            ph.states[i]
                                .iter()
                                .map(|v| if angle { v.to_degrees() } else { *v }),
                        );
                    }
                    x.push(ph.tf);
                    y.push(f64::NAN);
                }
                Series {
                    name: label.clone(),
                    x,
                    y,
                    dashed: false,
                    color: Some(k),
                }
            })
            .collect();
        let p = Plot {
            title: format!("{n} at every converged point"),
            x_label: "time (s)".into(),
            y_label: if angle {
                format!("{n} (deg)")
            } else {
                n.clone()
            },
            series,
            markers: Vec::new(),
            y_range: None,
        };
        plots.push((format!("state_{n}"), p.title.clone(), p.to_svg()));
    }
    plots
}

/// Writes `dir/report.html` for a sweep and returns its path.
pub fn write_sweep(s: &Summary, dir: &Path) -> std::io::Result<PathBuf> {
    let path = dir.join("report.html");
    atomic_write(&path, render_sweep(s, dir).as_bytes())?;
    Ok(path)
}
