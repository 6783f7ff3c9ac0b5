//! A self-contained HTML report of a solve: summary, cost terms, mesh history, and every plot
//! of [`crate::solution::Solution::plots`] behind a menu, with hover read-outs and legend
//! toggles. No network, no external scripts or fonts.

pub mod motion;

use crate::plot::esc;
use crate::solution::{Solution, SolutionError};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The style sheet of the reports (of a solve and of a sweep).
pub(crate) const STYLE: &str = r#"
body { font-family: sans-serif; margin: 1.5em; color: #222; max-width: 1100px; }
h1 { font-size: 1.4em; margin-bottom: 0.2em; }
.status-ok { color: #1a7f37; font-weight: bold; }
.status-bad { color: #b42318; font-weight: bold; }
.warnings { background: #fff8e1; border-left: 4px solid #e6a700; padding: 0.3em 1em; margin: 0.5em 0; }
.warnings ul { margin: 0.2em 0; padding-left: 1.2em; }
table { border-collapse: collapse; margin: 0.6em 0 1.2em 0; }
td, th { border: 1px solid #ddd; padding: 3px 8px; text-align: right; font-size: 0.9em; }
th { background: #f4f4f4; }
td.l, th.l { text-align: left; }
#controls { margin: 0.5em 0; }
.plot { display: none; position: relative; }
.plot.active { display: block; }
.plot svg { width: 100%; height: auto; border: 1px solid #eee; }
#tip { position: absolute; pointer-events: none; background: rgba(255,255,255,0.95);
       border: 1px solid #999; padding: 4px 6px; font-size: 12px; display: none;
       white-space: pre; z-index: 10; }
.hidden-series { opacity: 0.08; }
"#;

/// The script of the reports: the plot menu, legend toggles and hover read-outs.
const SCRIPT: &str = r#"
(function () {
  var select = document.getElementById('plot-select');
  function show(id) {
    document.querySelectorAll('.plot').forEach(function (p) {
      p.classList.toggle('active', p.id === id);
    });
  }
  select.addEventListener('change', function () { show(select.value); });
  // a link like report.html#plot=muscle_forces opens that plot (through the menu)
  var m = /(?:^#|&)plot=([^&]+)/.exec(window.location.hash);
  if (m) {
    var opt = select.querySelector('option[data-name="' + decodeURIComponent(m[1]) + '"]');
    if (opt) { select.value = opt.value; select.dispatchEvent(new Event('change')); }
  }
  show(select.value);
  document.body.setAttribute('data-ready', select.value);
  // legend entries toggle their series
  document.querySelectorAll('.plot').forEach(function (plot) {
    plot.querySelectorAll('.legend [data-series]').forEach(function (entry) {
      entry.style.cursor = 'pointer';
      entry.addEventListener('click', function () {
        var name = entry.getAttribute('data-series');
        plot.querySelectorAll('.series').forEach(function (s) {
          if (s.getAttribute('data-series') === name) { s.classList.toggle('hidden-series'); }
        });
        entry.classList.toggle('hidden-series');
      });
    });
  });
  // hover: the value of every visible series at the nearest point in x
  var tip = document.getElementById('tip');
  document.querySelectorAll('.plot svg').forEach(function (svg) {
    var lines = [];
    svg.querySelectorAll('.series').forEach(function (g) {
      var name = g.getAttribute('data-series');
      g.querySelectorAll('polyline').forEach(function (pl) {
        var px = pl.getAttribute('points').trim().split(/\s+/).map(function (p) { return p.split(',').map(Number); });
        var xy = (pl.getAttribute('data-xy') || '').trim().split(/\s+/).map(function (p) { return p.split(',').map(Number); });
        lines.push({ g: g, name: name, px: px, xy: xy });
      });
    });
    svg.addEventListener('mousemove', function (ev) {
      var pt = svg.createSVGPoint(); pt.x = ev.clientX; pt.y = ev.clientY;
      var p = pt.matrixTransform(svg.getScreenCTM().inverse());
      var best = {};
      lines.forEach(function (l) {
        if (l.g.classList.contains('hidden-series') || l.xy.length !== l.px.length) { return; }
        for (var i = 0; i < l.px.length; i++) {
          var d = Math.abs(l.px[i][0] - p.x);
          if (!(l.name in best) || d < best[l.name].d) { best[l.name] = { d: d, xy: l.xy[i] }; }
        }
      });
      var text = [];
      Object.keys(best).forEach(function (n) {
        if (best[n].d < 15) { text.push(n + ': ' + best[n].xy[1].toPrecision(5) + '  (x = ' + best[n].xy[0].toPrecision(5) + ')'); }
      });
      if (text.length === 0) { tip.style.display = 'none'; return; }
      tip.textContent = text.join('\n');
      tip.style.display = 'block';
      tip.style.left = (ev.pageX + 14) + 'px';
      tip.style.top = (ev.pageY + 14) + 'px';
    });
    svg.addEventListener('mouseleave', function () { tip.style.display = 'none'; });
  });
})();
"#;

/// The report as an HTML document.
pub fn render(sol: &Solution) -> String {
    let plots = sol.plots();
    let mut h = String::new();
    let ok = sol.status.is_success();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{name}: ocp report</title><style>{STYLE}{motion_style}</style></head><body>\n<h1>{name}</h1>\n<p>Status: <span class=\"{cls}\">{status}</span> ({msg}); objective <b>{obj:.10}</b> after {it} Ipopt iterations; largest constraint violation {viol:.1e}.</p>\n",
        name = esc(&sol.problem),
        motion_style = motion::STYLE,
        cls = if ok { "status-ok" } else { "status-bad" },
        status = esc(sol.status.as_str()),
        msg = esc(&sol.message),
        obj = sol.objective,
        it = sol.iterations,
        viol = sol.max_violation,
    );
    warnings_block(&mut h, &sol.warnings);
    if let Some(r) = &sol.reference {
        let _ = writeln!(
            h,
            "<p>Reference optimum {:.10}: relative error {:.2e} ({}).</p>",
            r.objective,
            r.error_rel,
            if r.ok {
                "within its tolerance"
            } else {
                "outside its tolerance"
            }
        );
    }
    h.push_str("<table><tr><th class=\"l\">cost term</th><th>weight</th><th>value</th><th>weighted</th></tr>\n");
    for c in &sol.costs {
        let _ = writeln!(
            h,
            "<tr><td class=\"l\">{}</td><td>{}</td><td>{:.6e}</td><td>{:.6e}</td></tr>",
            esc(&c.name),
            c.weight,
            c.value,
            c.weighted
        );
    }
    h.push_str("</table>\n");
    let _ = writeln!(
        h,
        "<table><tr><th class=\"l\">NLP</th><th>variables</th><th>constraints</th><th>Jacobian nonzeros</th><th>Hessian nonzeros</th><th>setup (s)</th><th>callbacks (s)</th><th>Ipopt (s)</th><th>total (s)</th></tr><tr><td class=\"l\"></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td></tr></table>",
        sol.nlp.variables,
        sol.nlp.constraints,
        sol.nlp.jacobian_nonzeros,
        sol.nlp.hessian_nonzeros,
        sol.timing_s.setup,
        sol.timing_s.callbacks,
        sol.timing_s.ipopt,
        sol.timing_s.total
    );
    if !sol.mesh_history.is_empty() {
        h.push_str("<table><tr><th>mesh</th><th class=\"l\">intervals per phase</th><th class=\"l\">points per phase</th><th>max error</th><th>Ipopt iterations</th><th>time (s)</th></tr>\n");
        for m in &sol.mesh_history {
            let _ = writeln!(
                h,
                "<tr><td>{}</td><td class=\"l\">{:?}</td><td class=\"l\">{:?}</td><td>{}</td><td>{}</td><td>{:.3}</td></tr>",
                m.iteration,
                m.intervals,
                m.points,
                m.max_error
                    .map(|e| format!("{e:.2e}"))
                    .unwrap_or_else(|| "-".into()),
                m.ipopt_iterations,
                m.time_s
            );
        }
        h.push_str("</table>\n");
    }
    if let Some(v) = &sol.verification {
        let _ = writeln!(
            h,
            "<h2 id=\"verification\">Forward re-simulation</h2>\n<p><small>Each phase integrated from its collocation start with the solution's own controls ({:?}, rtol {:.0e}; {} steps, {:.3} s): the largest deviation of every state from the collocation states.</small></p>\n<table id=\"verification-table\"><tr><th class=\"l\">phase</th><th class=\"l\">state</th><th>max |simulated − collocation|</th><th>at t (s)</th></tr>",
            v.options.method, v.options.rtol, v.stats.steps, v.time_s
        );
        for p in &v.phases {
            for d in &p.states {
                let _ = writeln!(
                    h,
                    "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{:.3e}</td><td>{:.4}</td></tr>",
                    esc(&p.phase),
                    esc(&d.state),
                    d.max_abs,
                    d.at_time
                );
            }
        }
        h.push_str("</table>\n");
    }
    if let Some(a) = &sol.animation {
        motion::section(&mut h, a);
    }
    margins_table(&mut h, sol);
    reactions_table(&mut h, sol);
    // time plots are marked for the animation's time cursor
    let plots: Vec<(String, String, String)> = plots
        .iter()
        .map(|(name, p)| {
            let svg = p.to_svg();
            let svg = if p.x_label.starts_with("time") {
                svg.replacen("<svg ", "<svg data-x=\"time\" ", 1)
            } else {
                svg
            };
            (name.clone(), p.title.clone(), svg)
        })
        .collect();
    plots_and_end(&mut h, &plots);
    h
}

/// The warnings of a solve (`<div id="warnings">`, one item each), nothing when there are none.
fn warnings_block(h: &mut String, warnings: &[String]) {
    if warnings.is_empty() {
        return;
    }
    let _ = writeln!(
        h,
        "<div id=\"warnings\" class=\"warnings\"><b>Warning{}</b> (the solution may mislead):<ul>",
        if warnings.len() == 1 { "" } else { "s" }
    );
    for w in warnings {
        let _ = writeln!(h, "<li>{}</li>", esc(w));
    }
    h.push_str("</ul></div>\n");
}

/// Ends a report: the menu of `plots` (name, title, SVG), one hidden section per plot, and
/// the script, then closes the document.
pub(crate) fn plots_and_end(h: &mut String, plots: &[(String, String, String)]) {
    h.push_str("<div id=\"controls\"><label for=\"plot-select\">Plot: </label><select id=\"plot-select\">\n");
    for (i, (name, title, _)) in plots.iter().enumerate() {
        let _ = writeln!(
            h,
            "<option value=\"plot-{i}\" data-name=\"{}\">{}</option>",
            esc(name),
            esc(title)
        );
    }
    h.push_str("</select> <small>(click a legend entry to hide or show a line; hover for values)</small></div>\n");
    for (i, (name, _, svg)) in plots.iter().enumerate() {
        let _ = writeln!(
            h,
            "<div class=\"plot\" id=\"plot-{i}\" data-name=\"{}\">{svg}</div>",
            esc(name)
        );
    }
    let _ = writeln!(
        h,
        "<div id=\"tip\"></div><script>{SCRIPT}</script></body></html>"
    );
}

/// Path and event constraints with their smallest margins, and the variable bounds that are
/// active somewhere.
fn margins_table(h: &mut String, sol: &Solution) {
    let rows: Vec<_> = sol
        .margins
        .iter()
        .filter(|m| m.kind == "path" || m.kind == "event" || m.active_fraction > 0.0)
        .collect();
    if rows.is_empty() {
        return;
    }
    let lim = |v: Option<f64>| v.map(|x| format!("{x:.6}")).unwrap_or_else(|| "-".into());
    h.push_str("<h2 id=\"margins\">Constraint margins</h2>\n<p><small>Inequality constraints, and the bounds of the variables that reach them: the smallest distance to a limit (negative = violated) and the share of points where the limit is active.</small></p>\n<table id=\"margins-table\"><tr><th class=\"l\">kind</th><th class=\"l\">phase</th><th class=\"l\">name</th><th>lower</th><th>upper</th><th>smallest margin</th><th>at t (s)</th><th class=\"l\">nearest limit</th><th>active at</th></tr>\n");
    for m in rows {
        let _ = writeln!(
            h,
            "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{:.3e}</td><td>{}</td><td class=\"l\">{}</td><td>{:.0} %</td></tr>",
            esc(&m.kind),
            esc(m.phase.as_deref().unwrap_or("-")),
            esc(&m.name),
            lim(m.lower),
            lim(m.upper),
            m.min_margin,
            m.at_time.map(|t| format!("{t:.4}")).unwrap_or_else(|| "-".into()),
            esc(&m.nearest),
            100.0 * m.active_fraction
        );
    }
    h.push_str("</table>\n");
}

/// Peak joint reaction force of every joint, in N and in body weights.
fn reactions_table(h: &mut String, sol: &Solution) {
    let mut peaks: Vec<(String, f64, f64)> = Vec::new();
    for p in &sol.phases {
        for (n, v) in &p.outputs {
            let Some(j) = n.strip_prefix("R_") else {
                continue;
            };
            if j.ends_with("_x") || j.ends_with("_y") {
                continue;
            }
            let (k, t) = v.iter().zip(&p.time).filter(|(v, _)| v.is_finite()).fold(
                (f64::NEG_INFINITY, f64::NAN),
                |a, (&v, &t)| {
                    if v > a.0 {
                        (v, t)
                    } else {
                        a
                    }
                },
            );
            match peaks.iter_mut().find(|e| e.0 == j) {
                Some(e) if k > e.1 => {
                    e.1 = k;
                    e.2 = t;
                }
                Some(_) => {}
                None => peaks.push((j.to_string(), k, t)),
            }
        }
    }
    if peaks.is_empty() {
        return;
    }
    h.push_str("<h2 id=\"reactions\">Joint reaction forces</h2>\n<table id=\"reactions-table\"><tr><th class=\"l\">joint</th><th>peak |R| (N)</th><th>peak (body weights)</th><th>at t (s)</th></tr>\n");
    for (j, k, t) in peaks {
        let bw = sol
            .body_weight
            .filter(|w| *w > 0.0)
            .map(|w| format!("{:.2}", k / w))
            .unwrap_or_else(|| "-".into());
        let _ = writeln!(
            h,
            "<tr><td class=\"l\">{}</td><td>{k:.1}</td><td>{bw}</td><td>{t:.4}</td></tr>",
            esc(&j)
        );
    }
    h.push_str("</table>\n");
}

/// Writes `dir/report.html` and returns its path.
pub fn write(sol: &Solution, dir: &Path) -> std::io::Result<PathBuf> {
    let path = dir.join("report.html");
    crate::solution::atomic_write(&path, render(sol).as_bytes())?;
    Ok(path)
}

/// Writes everything a solve leaves in `dir`: the solution's own files
/// ([`Solution::write_files`]), `dir/report.html`, and last the commit record `summary.json`
/// listing them (see [`crate::io::begin_output`]). Each file is written under a temporary name
/// and renamed, so a killed run leaves every file either as it was or complete, and a summary
/// only when every file it lists is there.
pub fn write_solution(sol: &Solution, dir: &Path) -> Result<(), SolutionError> {
    let previous = sol.begin_writing(dir)?;
    let mut files = sol.write_files(dir)?;
    write(sol, dir).map_err(|cause| SolutionError::Io {
        path: dir.join("report.html").display().to_string(),
        cause,
    })?;
    files.push("report.html".into());
    sol.commit(dir, &previous, &files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escaping() {
        assert_eq!(esc("<a & \"b\">"), "&lt;a &amp; &quot;b&quot;&gt;");
    }
}
