//! The report's animation: the solution's stick figures ([`crate::solution::animation`]) as
//! data in the page, drawn on a canvas by a small script: play/pause, a time slider that moves
//! a cursor over every time plot (a click on a plot moves the slider), and sagittal, frontal
//! and orbiting 3-D views (drag to turn). Self-contained, like the rest of the report.
//!
//! For tests and links, `report.html#frame=K&view=frontal` sets the slider and the view
//! through their own events; after each still frame the canvas carries `data-frame` and a
//! checksum of its pixels, `data-sum`.

use crate::solution::animation::Animation;
use serde_json::{json, Value};
use std::fmt::Write as _;

/// 0.1 mm.
fn r4(x: f64) -> Value {
    json!((x * 1e4).round() / 1e4)
}

fn points(ps: &[[f64; 3]]) -> Value {
    Value::Array(ps.iter().flat_map(|p| p.iter().map(|&x| r4(x))).collect())
}

/// The animation as the page's data: coordinates flattened (x, y, z, x, …) and rounded.
fn data(a: &Animation) -> Value {
    let frames: Vec<Value> = a
        .frames
        .iter()
        .map(|f| {
            let mut v = json!({
                "t": f.t,
                "p": f.phase,
                "b": f.figure.bones.iter().map(|b| points(b)).collect::<Vec<_>>(),
                "m": f.figure.muscles.iter().map(|m| points(m)).collect::<Vec<_>>(),
                "a": f.activation.iter().map(|&x| (x * 1e3).round() / 1e3).collect::<Vec<_>>(),
            });
            if let Some(g) = &f.ghost {
                v["g"] = Value::Array(g.iter().map(|b| points(b)).collect());
            }
            v
        })
        .collect();
    json!({
        "planar": a.planar,
        "phases": a.phases,
        "muscles": a.muscles,
        "scenery": a.scenery.iter().map(|l| points(l)).collect::<Vec<_>>(),
        "frames": frames,
    })
}

/// The "Motion" section of the report: canvas, controls, the data and the script.
pub fn section(h: &mut String, a: &Animation) {
    if a.frames.is_empty() {
        return;
    }
    let ghost = a.frames.iter().any(|f| f.ghost.is_some());
    let _ = writeln!(
        h,
        "<h2 id=\"motion\">Motion</h2>\n<p><small>The model's bones and muscle paths at the \
         solution's coordinates, muscles coloured by activation (blue 0 → red 1){}. Drag to \
         turn the 3-D view; click a time plot to jump there.</small></p>",
        if ghost {
            "; the recorded motion as a grey ghost"
        } else {
            ""
        }
    );
    h.push_str(
        "<div id=\"anim\"><canvas id=\"anim-canvas\" width=\"720\" height=\"480\"></canvas>\
         <div id=\"anim-controls\"><button id=\"anim-play\" type=\"button\">play</button> \
         <input id=\"anim-slider\" type=\"range\" min=\"0\" max=\"0\" value=\"0\" step=\"1\"> \
         <span id=\"anim-time\"></span> <label for=\"anim-view\">view: </label>\
         <select id=\"anim-view\">",
    );
    let views: &[(&str, &str)] = if a.planar {
        &[("sagittal", "sagittal"), ("orbit", "3-D (orbit)")]
    } else {
        &[
            ("orbit", "3-D (orbit)"),
            ("frontal", "frontal"),
            ("sagittal", "sagittal"),
        ]
    };
    for (v, label) in views {
        let _ = write!(h, "<option value=\"{v}\">{label}</option>");
    }
    h.push_str("</select></div></div>\n");
    // `</` cannot end the data early: JSON escapes it as `<\/`
    let text = data(a).to_string().replace("</", "<\\/");
    let _ = writeln!(
        h,
        "<script type=\"application/json\" id=\"anim-data\">{text}</script>\n<script>{SCRIPT}</script>"
    );
}

/// The style of the section.
pub const STYLE: &str = r#"
#anim canvas { border: 1px solid #eee; max-width: 100%; cursor: grab; background: #fff; }
#anim-controls { margin: 0.3em 0 1em 0; }
#anim-slider { width: 380px; vertical-align: middle; }
.time-cursor { stroke: #b42318; stroke-width: 1.2; pointer-events: none; }
"#;

const SCRIPT: &str = r#"
(function () {
  var A = JSON.parse(document.getElementById('anim-data').textContent);
  var canvas = document.getElementById('anim-canvas'), ctx = canvas.getContext('2d', { willReadFrequently: true });
  var slider = document.getElementById('anim-slider'), play = document.getElementById('anim-play');
  var view = document.getElementById('anim-view'), label = document.getElementById('anim-time');
  var F = A.frames, n = F.length, frame = 0, playing = false, azimuth = 0.7, tilt = 0.3;
  slider.max = String(n - 1);
  function pt(a, k) { return [a[3 * k], a[3 * k + 1], a[3 * k + 2]]; }
  function proj(p) {
    var v = view.value;
    if (v === 'sagittal') { return [p[0], p[1]]; }
    if (v === 'frontal') { return [-p[2], p[1]]; }
    var c = Math.cos(azimuth), s = Math.sin(azimuth);
    var x = p[0] * c + p[2] * s, z = -p[0] * s + p[2] * c;
    return [x, p[1] * Math.cos(tilt) - z * Math.sin(tilt)];
  }
  function each(fn) {
    F.forEach(function (f) {
      f.b.concat(f.m, f.g || []).forEach(function (a) { for (var k = 0; 3 * k < a.length; k++) { fn(pt(a, k)); } });
    });
    A.scenery.forEach(function (a) { for (var k = 0; 3 * k < a.length; k++) { fn(pt(a, k)); } });
  }
  var fit;
  function refit() {
    var lo = [Infinity, Infinity], hi = [-Infinity, -Infinity];
    if (view.value === 'orbit') {
      // a sphere around everything: the scale stays while the view turns
      var c = [0, 0, 0], m = 0;
      each(function (p) { c[0] += p[0]; c[1] += p[1]; c[2] += p[2]; m++; });
      c = c.map(function (x) { return x / Math.max(m, 1); });
      var r = 1e-6;
      each(function (p) { r = Math.max(r, Math.hypot(p[0] - c[0], p[1] - c[1], p[2] - c[2])); });
      fit = { cx: 0, cy: 0, s: 0, centre: c, r: r };
    } else {
      each(function (p) { var q = proj(p); lo = [Math.min(lo[0], q[0]), Math.min(lo[1], q[1])]; hi = [Math.max(hi[0], q[0]), Math.max(hi[1], q[1])]; });
      var s = 0.9 * Math.min(canvas.width / Math.max(hi[0] - lo[0], 1e-6), canvas.height / Math.max(hi[1] - lo[1], 1e-6));
      fit = { s: s, cx: (lo[0] + hi[0]) / 2, cy: (lo[1] + hi[1]) / 2 };
    }
  }
  function screen(p) {
    if (fit.centre) {
      var q = proj([p[0] - fit.centre[0], p[1] - fit.centre[1], p[2] - fit.centre[2]]);
      var s = 0.45 * Math.min(canvas.width, canvas.height) / fit.r;
      return [canvas.width / 2 + s * q[0], canvas.height / 2 - s * q[1]];
    }
    var q = proj(p);
    return [canvas.width / 2 + fit.s * (q[0] - fit.cx), canvas.height / 2 - fit.s * (q[1] - fit.cy)];
  }
  function line(a, style, width, dash) {
    if (a.length < 6) { return; }
    ctx.beginPath();
    for (var k = 0; 3 * k < a.length; k++) { var s = screen(pt(a, k)); if (k === 0) { ctx.moveTo(s[0], s[1]); } else { ctx.lineTo(s[0], s[1]); } }
    ctx.strokeStyle = style; ctx.lineWidth = width; ctx.setLineDash(dash || []); ctx.stroke();
  }
  function colour(a) {
    return 'rgb(' + Math.round(40 + 200 * a) + ',' + Math.round(90 * (1 - a) + 30) + ',' + Math.round(220 * (1 - a) + 20) + ')';
  }
  var cursors = [];
  function draw() {
    var f = F[frame];
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    ctx.lineCap = 'round'; ctx.lineJoin = 'round';
    A.scenery.forEach(function (a) { line(a, '#bbb', 1, [4, 4]); });
    (f.g || []).forEach(function (b) { line(b, 'rgba(120,120,120,0.35)', 7); });
    f.m.forEach(function (m, i) { line(m, colour(f.a[i] || 0), 1 + 2 * (f.a[i] || 0)); });
    f.b.forEach(function (b) { line(b, '#222', 4); });
    f.b.forEach(function (b) { [0, 1].forEach(function (k) { var s = screen(pt(b, k)); ctx.beginPath(); ctx.arc(s[0], s[1], 3.5, 0, 2 * Math.PI); ctx.fillStyle = '#fff'; ctx.fill(); ctx.strokeStyle = '#222'; ctx.lineWidth = 1.5; ctx.setLineDash([]); ctx.stroke(); }); });
    label.textContent = 't = ' + f.t.toFixed(3) + ' s (' + A.phases[f.p] + ')';
    cursors.forEach(function (c) { var x = c.a + c.b * f.t; c.line.setAttribute('x1', x); c.line.setAttribute('x2', x); });
    if (!playing) {
      var d = ctx.getImageData(0, 0, canvas.width, canvas.height).data, sum = 0;
      for (var i = 0; i < d.length; i += 4) { sum = (sum * 31 + d[i] + 3 * d[i + 1] + 7 * d[i + 2] + 11 * d[i + 3]) % 1000000007; }
      canvas.setAttribute('data-frame', String(frame));
      canvas.setAttribute('data-view', view.value);
      canvas.setAttribute('data-sum', String(sum));
    }
  }
  function nearest(t) {
    var best = 0;
    for (var i = 0; i < n; i++) { if (Math.abs(F[i].t - t) < Math.abs(F[best].t - t)) { best = i; } }
    return best;
  }
  // a cursor on every plot whose x axis is time, at the slider's time
  document.querySelectorAll('svg[data-x="time"]').forEach(function (svg) {
    var pl = svg.querySelector('polyline[data-xy]');
    if (!pl) { return; }
    var px = pl.getAttribute('points').trim().split(/\s+/).map(function (p) { return p.split(',').map(Number); });
    var xy = pl.getAttribute('data-xy').trim().split(/\s+/).map(function (p) { return p.split(',').map(Number); });
    var i = 0, j = xy.length - 1;
    if (j < 1 || xy[j][0] === xy[i][0]) { return; }
    var b = (px[j][0] - px[i][0]) / (xy[j][0] - xy[i][0]), a = px[i][0] - b * xy[i][0];
    var vb = svg.viewBox.baseVal, l = document.createElementNS('http://www.w3.org/2000/svg', 'line');
    l.setAttribute('class', 'time-cursor'); l.setAttribute('y1', 0); l.setAttribute('y2', vb.height);
    svg.appendChild(l);
    cursors.push({ a: a, b: b, line: l });
    svg.addEventListener('click', function (ev) {
      var p = svg.createSVGPoint(); p.x = ev.clientX; p.y = ev.clientY;
      var q = p.matrixTransform(svg.getScreenCTM().inverse());
      slider.value = String(nearest((q.x - a) / b));
      slider.dispatchEvent(new Event('input'));
    });
  });
  slider.addEventListener('input', function () { frame = Number(slider.value); draw(); });
  view.addEventListener('change', function () { refit(); draw(); });
  var start = 0, t0 = 0;
  function tick(now) {
    if (!playing) { return; }
    var span = F[n - 1].t - F[0].t, t = F[0].t + ((t0 - F[0].t + (now - start) / 1000) % Math.max(span, 1e-9));
    frame = nearest(t); slider.value = String(frame);
    if (view.value === 'orbit' && !dragging) { azimuth += 0.004; }
    draw();
    requestAnimationFrame(tick);
  }
  play.addEventListener('click', function () {
    playing = !playing;
    play.textContent = playing ? 'pause' : 'play';
    if (playing) { start = performance.now(); t0 = F[frame].t; requestAnimationFrame(tick); } else { draw(); }
  });
  var dragging = null;
  canvas.addEventListener('mousedown', function (ev) { dragging = [ev.clientX, ev.clientY, azimuth, tilt]; });
  window.addEventListener('mouseup', function () { dragging = null; });
  window.addEventListener('mousemove', function (ev) {
    if (!dragging || view.value !== 'orbit') { return; }
    azimuth = dragging[2] + (ev.clientX - dragging[0]) / 150;
    tilt = Math.max(-1.4, Math.min(1.4, dragging[3] + (ev.clientY - dragging[1]) / 150));
    if (!playing) { draw(); }
  });
  refit();
  draw();
  // report.html#frame=K&view=V: through the controls' own events
  var params = {};
  window.location.hash.replace(/^#/, '').split('&').forEach(function (kv) { var p = kv.split('='); if (p.length === 2) { params[p[0]] = decodeURIComponent(p[1]); } });
  if (params.view && view.querySelector('option[value="' + params.view + '"]')) { view.value = params.view; view.dispatchEvent(new Event('change')); }
  if (params.frame) { slider.value = params.frame; slider.dispatchEvent(new Event('input')); }
  document.body.setAttribute('data-anim-ready', String(n));
})();
"#;

/// A page with the animation alone (for a model's motion outside a solve's report).
pub fn page(title: &str, a: &Animation) -> String {
    let mut h = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{t}</title><style>{}{STYLE}</style></head><body>\n<h1>{t}</h1>\n",
        super::STYLE,
        t = crate::plot::esc(title)
    );
    section(&mut h, a);
    h.push_str("</body></html>\n");
    h
}
