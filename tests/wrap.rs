//! Wrapping (`biomech::wrap`): OpenSim's quadrant semantics on cylinders and spheres with
//! lengths worked out by hand, the shortest path over an ellipsoid against the sphere's closed
//! form, derivatives against central differences, continuity where a path starts touching,
//! and the DAS3 serratus anterior over the thorax ellipsoid.

#![allow(clippy::needless_range_loop)]

mod common;
use common::shoulder;
use num_dual::Dual64;
use ocp::biomech::shoulder::das3_equilibrium;
use ocp::biomech::vec3;
use ocp::biomech::wrap::CylinderTangents::{OpenSim, Shortest};
use ocp::biomech::wrap::{
    cylinder, cylinder_wrap, ellipsoid, ellipsoid_path, sphere, Quadrant, WrapAction,
};
use std::f64::consts::PI;

const INF: f64 = f64::INFINITY;
/// The DAS3 thorax ellipsoid `serr_ant` (m).
const THORAX: [f64; 3] = [0.147, 0.2079, 0.0944];

fn d(v: [f64; 3]) -> [Dual64; 3] {
    v.map(Dual64::from)
}

fn quadrant(s: &str) -> Quadrant {
    Quadrant::parse(s).unwrap()
}

fn close(x: f64, y: f64, tol: f64, what: &str) {
    assert!((x - y).abs() <= tol, "{what}: {x} vs {y} (tolerance {tol})");
}

fn dist(p: [f64; 3], s: [f64; 3]) -> f64 {
    ((0..3).map(|i| (s[i] - p[i]).powi(2)).sum::<f64>()).sqrt()
}

/// The sphere's wrap in closed form, written out again here: two tangents and the short arc
/// of the great circle through P and S.
fn sphere_closed_form(p: [f64; 3], s: [f64; 3], r: f64) -> f64 {
    let n = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let (np, ns) = (n(p), n(s));
    let theta = ((p[0] * s[0] + p[1] * s[1] + p[2] * s[2]) / (np * ns)).acos();
    (np * np - r * r).sqrt()
        + (ns * ns - r * r).sqrt()
        + r * (theta - (r / np).acos() - (r / ns).acos())
}

// ---------------------------------------------------------------------------------------
// Cylinders and spheres with quadrants (OpenSim's WrapCylinder.cpp and WrapSphere.cpp)
// ---------------------------------------------------------------------------------------

/// P = (−2, 0.2), S = (2, 0.2) round a unit cylinder: the straight segment crosses it on the
/// +y side. Quadrant `y` wraps it there, mandatorily: 2√(4.04 − 1) + θ − 2α with
/// θ = π − 2 atan(0.1) and α = acos(1/√4.04). Quadrant `-y` puts both points on the
/// inactive side: OpenSim forces the path round the −y side, the long way:
/// 2√3.04 + π + 2 atan(0.1) − 2α. Without a quadrant it is the short way again.
#[test]
fn cylinder_quadrants_choose_the_side_with_known_lengths() {
    let (p, s) = ([-2.0, 0.2, 0.0], [2.0, 0.2, 0.0]);
    let alpha = (1.0 / 4.04f64.sqrt()).acos();
    let tangents = 2.0 * 3.04f64.sqrt();
    let short = tangents + PI - 2.0 * 0.1f64.atan() - 2.0 * alpha;
    let long = tangents + PI + 2.0 * 0.1f64.atan() - 2.0 * alpha;
    for (q, want, action) in [
        ("y", short, WrapAction::Mandatory),
        ("-y", long, WrapAction::Forced),
        ("all", short, WrapAction::Mandatory),
    ] {
        let (l, a) = cylinder(d(p), d(s), 1.0, INF, quadrant(q));
        assert_eq!(a, action, "{q}");
        close(l.re, want, 1e-12, q);
    }
    // a rise of 0.7 along the axis: the shortest path is the helix unrolled; OpenSim's
    // tangent points (on the plane through P, S and its apex point) make it a little longer
    let s7 = [2.0, 0.2, 0.7];
    let shortest = cylinder_wrap(d(p), d(s7), 1.0, INF, quadrant("-y"), Shortest);
    let t = shortest.1.unwrap();
    let shortest = t.length(&d(p), &d(s7)).re;
    close(shortest, (long * long + 0.49).sqrt(), 1e-12, "forced helix");
    let (l, _) = cylinder(d(p), d(s7), 1.0, INF, quadrant("-y"));
    assert!(
        l.re > shortest && l.re < shortest + 1e-3,
        "{} vs {shortest}",
        l.re
    );

    // mandatory, but round the active side although it is the longer way (as OpenSim does for
    // DAS3's pron_quad and supinator cylinders): quadrant y, P active, S not; P's clockwise
    // tangent point is the active one, so the path goes clockwise over +y
    let (p, s) = ([-1.5, 0.1, 0.0], [1.2, -0.3, 0.0]);
    let (dp, ds) = (1.5f64.hypot(0.1), 1.2f64.hypot(-0.3));
    let (a1, a2) = (0.1f64.atan2(-1.5), (-0.3f64).atan2(1.2));
    let (al1, al2) = ((1.0 / dp).acos(), (1.0 / ds).acos());
    let tan = (dp * dp - 1.0).sqrt() + (ds * ds - 1.0).sqrt();
    let over_top = tan + (a1 - a2) - al1 - al2;
    let under = tan + (2.0 * PI - (a1 - a2)) - al1 - al2;
    assert!(under < over_top, "the clockwise way is the longer one here");
    let (l, a) = cylinder(d(p), d(s), 1.0, INF, quadrant("y"));
    assert_eq!(a, WrapAction::Mandatory);
    close(l.re, over_top, 1e-12, "mandatory over the active side");
    let (l, _) = cylinder(d(p), d(s), 1.0, INF, Quadrant::All);
    close(l.re, under, 1e-12, "no quadrant: the short way");

    // the line misses, passing the cylinder on its inactive side; P inactive, S active:
    // forced round the +x side (counter-clockwise from P's tangent point at a1 + α1 to S's
    // at a2 − α2) when the line's closest point to the axis is on the inactive side
    let (p, s) = ([-2.5, -2.0, 0.0], [0.1, 2.5, 0.0]);
    let (l, a) = cylinder(d(p), d(s), 1.0, INF, quadrant("x"));
    assert_eq!(a, WrapAction::Forced);
    let (dp, ds) = (2.5f64.hypot(2.0), 0.1f64.hypot(2.5));
    let (a1, a2) = ((-2.0f64).atan2(-2.5), 2.5f64.atan2(0.1));
    let ccw = (a2 - a1) - (1.0 / dp).acos() - (1.0 / ds).acos();
    let want = (dp * dp - 1.0).sqrt() + (ds * ds - 1.0).sqrt() + ccw;
    close(l.re, want, 1e-12, "forced round the active side");
    assert!(l.re > dist(p, s) + 1.0);
    // ... and straight when the closest point is on the active side
    let (p, s) = ([-0.1, 2.5, 0.0], [2.5, -2.0, 0.0]);
    let (l, a) = cylinder(d(p), d(s), 1.0, INF, quadrant("x"));
    assert_eq!(a, WrapAction::NoWrap);
    close(l.re, dist(p, s), 1e-15, "straight");
    // OpenSim's tangent points can pick a direction in which the tangents cross (the line
    // passes below the cylinder, P's counter-clockwise tangent point is the active one): the
    // path then winds a full turn further ("long wrap"), as OpenSim computes it
    let (p, s) = ([-2.5, -1.2, 0.0], [0.5, -1.3, 0.0]);
    let (l, a) = cylinder(d(p), d(s), 1.0, INF, quadrant("x"));
    assert_eq!(a, WrapAction::Forced);
    let (dp, ds) = (2.5f64.hypot(1.2), 0.5f64.hypot(1.3));
    let (a1, a2) = ((-1.2f64).atan2(-2.5), (-1.3f64).atan2(0.5));
    let raw = (a2 - a1) - (1.0 / dp).acos() - (1.0 / ds).acos();
    assert!(raw < 0.0);
    let want = (dp * dp - 1.0).sqrt() + (ds * ds - 1.0).sqrt() + raw + 2.0 * PI;
    close(l.re, want, 1e-12, "a full turn");
    // OpenSim's own turn there is 2π − θ with θ = raw the signed angle from r1 to r2 (here
    // negative): more than a full turn, 2|θ| longer
    let as_opensim = OpenSim {
        single: true,
        long_turn_as_opensim: true,
    };
    let (_, t) = cylinder_wrap(d(p), d(s), 1.0, INF, quadrant("x"), as_opensim);
    let theta = raw;
    assert!(theta < 0.0 && theta > -PI);
    close(
        t.unwrap().length(&d(p), &d(s)).re,
        want - 2.0 * theta,
        1e-12,
        "OpenSim's turn",
    );
    // both on the active side and missing: straight
    let (_, a) = cylinder(
        d([1.5, -2.0, 0.0]),
        d([1.6, 2.0, 0.0]),
        1.0,
        INF,
        quadrant("x"),
    );
    assert_eq!(a, WrapAction::NoWrap);
    // an end point inside: straight
    let (l, a) = cylinder(d([0.5, 0.2, 0.0]), d(s), 1.0, INF, quadrant("x"));
    assert_eq!(a, WrapAction::Inside);
    close(l.re, dist([0.5, 0.2, 0.0], s), 1e-15, "inside");
}

/// A finite cylinder: the helix's tangent points are at the heights where the unrolled
/// straight line meets them, here 1 + 0.4·t/L ≈ 1.157 and 1 + 0.4·(t + arc)/L ≈ 1.243
/// (t = √3.01, arc = π − 2 atan(0.05) − 2 acos(1/√4.01), L = 2t + arc). When both lie beyond
/// the ends the segment stays straight.
#[test]
fn finite_cylinders_wrap_only_between_their_ends() {
    let (p, s) = ([-2.0, 0.1, 1.0], [2.0, 0.1, 1.4]);
    let t = 3.01f64.sqrt();
    let arc = PI - 2.0 * 0.05f64.atan() - 2.0 * (1.0 / 4.01f64.sqrt()).acos();
    let l2 = 2.0 * t + arc;
    let (z1, z2) = (1.0 + 0.4 * t / l2, 1.0 + 0.4 * (t + arc) / l2);
    assert!(
        z1 > 1.15 && z1 < 1.16 && z2 > 1.24 && z2 < 1.25,
        "{z1} {z2}"
    );
    let helix = (l2 * l2 + 0.16).sqrt();
    let shortest = |length: f64| cylinder_wrap(d(p), d(s), 1.0, length, Quadrant::All, Shortest);
    for (length, wraps) in [
        (2.0 * z1 - 1e-6, false),
        (2.0 * z1 + 1e-6, true),
        (INF, true),
    ] {
        let (a, t) = shortest(length);
        assert_eq!(a.wraps() && t.is_some(), wraps, "length {length}");
        let l = t.map_or(dist(p, s), |t| t.length(&d(p), &d(s)).re);
        close(l, if wraps { helix } else { dist(p, s) }, 1e-12, "length");
    }
    // OpenSim's tangent points are elsewhere (both between P's and S's heights here), and
    // its cut-off is at the lower of them
    let opensim = cylinder_wrap(
        d(p),
        d(s),
        1.0,
        INF,
        Quadrant::All,
        OpenSim {
            single: true,
            long_turn_as_opensim: false,
        },
    );
    let t = opensim.1.unwrap();
    let (o1, o2) = (t.r1[2].re, t.r2[2].re);
    assert!(
        1.0 < o1 && o1 < o2 && o2 < 1.4 && (o1 - z1).abs() > 1e-4,
        "{o1} {o2}"
    );
    for (length, wraps) in [(2.0 * o1 - 1e-6, false), (2.0 * o1 + 1e-6, true)] {
        let (_, a) = cylinder(d(p), d(s), 1.0, length, Quadrant::All);
        assert_eq!(a.wraps(), wraps, "OpenSim, length {length}");
    }
    // the same below the lower end, and with a forced wrap (round −y, with other heights)
    let low = |v: [f64; 3]| [v[0], v[1], -v[2]];
    let (_, a) = cylinder(d(low(p)), d(low(s)), 1.0, 2.0, quadrant("-y"));
    assert_eq!(a, WrapAction::NoWrap);
    let (_, a) = cylinder(d(low(p)), d(low(s)), 1.0, 2.6, quadrant("-y"));
    assert_eq!(a, WrapAction::Forced);
}

/// Spheres: OpenSim wraps only segments that cross the sphere, whatever the quadrant. With
/// both ends on the inactive side it goes the far way round the great circle of P, S and
/// the centre: 2√3.04 + 2π − θ − 2α, θ = π − 2 atan(0.1). OpenSim calls that wrap forced
/// (`wrapped`): a sphere's wrap is mandatory only with an end point on the active side.
#[test]
fn sphere_quadrants_with_known_lengths() {
    let (p, s) = ([-2.0, -0.2, 0.0], [2.0, -0.2, 0.0]);
    let alpha = (1.0 / 4.04f64.sqrt()).acos();
    let theta = PI - 2.0 * 0.1f64.atan();
    let tangents = 2.0 * 3.04f64.sqrt();
    let (l, a) = sphere(d(p), d(s), 1.0, quadrant("y"));
    assert_eq!(a, WrapAction::Forced);
    close(
        l.re,
        tangents + 2.0 * PI - theta - 2.0 * alpha,
        1e-12,
        "far side",
    );
    let (l, a) = sphere(d(p), d(s), 1.0, quadrant("-y"));
    assert_eq!(a, WrapAction::Mandatory);
    close(
        l.re,
        tangents + theta - 2.0 * alpha,
        1e-12,
        "both active: short",
    );
    close(
        l.re,
        sphere_closed_form(p, s, 1.0),
        1e-12,
        "the closed form",
    );
    // without a quadrant the same length, and forced
    let (l, a) = sphere(d(p), d(s), 1.0, Quadrant::All);
    assert_eq!(a, WrapAction::Forced);
    close(l.re, tangents + theta - 2.0 * alpha, 1e-12, "all: short");
    // a miss stays straight even with both ends on the inactive side (no forcing)
    let (l, a) = sphere(
        d([-2.0, -1.5, 0.0]),
        d([2.0, -1.5, 0.0]),
        1.0,
        quadrant("y"),
    );
    assert_eq!(a, WrapAction::NoWrap);
    close(l.re, 4.0, 1e-15, "straight");
}

/// Forced and quadrant-chosen cylinder wraps have exact derivatives too (dual numbers against
/// central differences of the length).
#[test]
fn cylinder_derivatives_match_central_differences() {
    for (p, s, q) in [
        ([-2.0, 0.2, 0.1], [2.0, 0.3, 0.8], "-y"),
        ([-1.5, 0.1, 0.0], [1.2, -0.3, 0.4], "y"),
        ([-2.5, -1.2, -0.3], [0.5, -1.3, 0.2], "x"),
    ] {
        let (_, a) = cylinder(d(p), d(s), 1.0, INF, quadrant(q));
        assert!(a.wraps());
        check_derivatives(
            |pp, ss| cylinder(pp, ss, 1.0, INF, quadrant(q)).0,
            p,
            s,
            1e-8,
        );
    }
}

// ---------------------------------------------------------------------------------------
// Ellipsoids
// ---------------------------------------------------------------------------------------

/// Dual-number derivatives of `len` along each coordinate of P and S against central
/// differences (h = 1e-6).
fn check_derivatives(
    len: impl Fn([Dual64; 3], [Dual64; 3]) -> Dual64,
    p: [f64; 3],
    s: [f64; 3],
    tol: f64,
) {
    let h = 1e-6;
    for k in 0..6 {
        let seed = |v: [f64; 3], off: usize| {
            let mut x = d(v);
            if k >= off && k < off + 3 {
                x[k - off] = Dual64::new(v[k - off], 1.0);
            }
            x
        };
        let dl = len(seed(p, 0), seed(s, 3)).eps;
        let shift = |v: [f64; 3], off: usize, by: f64| {
            let mut x = v;
            if k >= off && k < off + 3 {
                x[k - off] += by;
            }
            d(x)
        };
        let fd = (len(shift(p, 0, h), shift(s, 3, h)).re
            - len(shift(p, 0, -h), shift(s, 3, -h)).re)
            / (2.0 * h);
        close(
            dl,
            fd,
            tol,
            &format!("∂l/∂{}", ["Px", "Py", "Pz", "Sx", "Sy", "Sz"][k]),
        );
    }
}

/// Configurations in the thorax ellipsoid's frame, most like the serratus anterior's (P on
/// the scapula, behind; S on the ribs, just off the surface), with surface arcs of 0.5–1.3 rad
/// in the sphere-mapped frame.
const THORAX_CASES: [([f64; 3], [f64; 3]); 5] = [
    ([-0.02, 0.09, -0.09], [0.138, -0.0612, -0.0238]),
    ([0.05, 0.1, -0.08], [0.12, -0.1, 0.05]),
    ([-0.12, 0.15, -0.05], [0.14, 0.06, -0.02]),
    ([0.02, -0.21, -0.07], [0.09, 0.13, -0.06]),
    ([0.1, 0.15, 0.06], [-0.12, -0.1, 0.04]),
];

/// With three equal radii the shortest path is the sphere's great-circle wrap: the solver's
/// curvature-corrected chords are exact for a sphere, so it agrees to rounding.
#[test]
fn ellipsoid_with_equal_radii_is_the_sphere() {
    let r = 0.1;
    let cases = [
        ([-0.2, 0.02, 0.01], [0.15, -0.05, 0.03]),
        ([-0.12, 0.1, -0.05], [0.05, -0.09, 0.13]),
        ([0.0, 0.0, 0.3], [0.02, 0.01, -0.101]), // S just off the surface, a long arc
        ([-0.3, 0.05, 0.0], [0.3, -0.04, 0.01]),
    ];
    for (p, s) in cases {
        let (l, a) = ellipsoid(d(p), d(s), [r; 3], Quadrant::All);
        assert_eq!(a, WrapAction::Mandatory);
        let want = sphere_closed_form(p, s, r);
        close(l.re, want, 1e-10, "equal radii");
        close(
            sphere(d(p), d(s), r, Quadrant::All).0.re,
            want,
            1e-12,
            "wrap::sphere",
        );
        // the tangent points are the sphere's: |P − T|² + R² = |P|²
        let path = ellipsoid_path(p, s, [r; 3]).unwrap();
        let t = path.points[0];
        let pp: f64 = p.iter().map(|x| x * x).sum();
        close(dist(p, t).powi(2) + r * r, pp, 1e-12, "tangent point");
    }
    // a miss and an end point inside stay straight
    let (l, a) = ellipsoid(
        d([-0.2, 0.15, 0.0]),
        d([0.2, 0.15, 0.0]),
        [r; 3],
        Quadrant::All,
    );
    assert_eq!(a, WrapAction::NoWrap);
    close(l.re, 0.4, 1e-15, "miss");
    let (_, a) = ellipsoid(
        d([-0.2, 0.0, 0.0]),
        d([0.05, 0.0, 0.05]),
        [r; 3],
        Quadrant::All,
    );
    assert_eq!(a, WrapAction::Inside);
}

/// An ellipsoid with one radius 0.1 % larger lies between its two spheres, and so does its
/// shortest wrapping path: L(R) < L < L(1.001 R), and it is close to L(R).
#[test]
fn nearly_spherical_ellipsoid_lies_between_its_spheres() {
    let r = 0.1;
    let delta = 1e-3;
    for (p, s) in [
        ([-0.2, 0.02, 0.01], [0.15, -0.05, 0.03]),
        ([-0.12, 0.1, -0.05], [0.05, -0.09, 0.13]),
    ] {
        let (lo, hi) = (
            sphere_closed_form(p, s, r),
            sphere_closed_form(p, s, r * (1.0 + delta)),
        );
        for k in 0..3 {
            let mut radii = [r; 3];
            radii[k] *= 1.0 + delta;
            let (l, _) = ellipsoid(d(p), d(s), radii, Quadrant::All);
            assert!(
                l.re > lo && l.re < hi,
                "radius {k} larger: {} not in ({lo}, {hi})",
                l.re
            );
            assert!(
                l.re - lo < 0.8 * (hi - lo),
                "close to the sphere: {}",
                l.re - lo
            );
        }
    }
}

/// The envelope theorem at work: the derivatives (exact for the computed length) against
/// central differences, for a triaxial ellipsoid (the thorax) and a near-sphere.
#[test]
fn ellipsoid_derivatives_match_central_differences() {
    for (p, s) in THORAX_CASES {
        let path = ellipsoid_path(p, s, THORAX).expect("wraps");
        assert!(
            path.iterations <= 8,
            "{} Newton iterations",
            path.iterations
        );
        check_derivatives(
            |pp, ss| ellipsoid(pp, ss, THORAX, Quadrant::All).0,
            p,
            s,
            2e-8,
        );
    }
    let (p, s) = ([-0.2, 0.02, 0.01], [0.15, -0.05, 0.03]);
    check_derivatives(
        |pp, ss| ellipsoid(pp, ss, [0.1, 0.1001, 0.1], Quadrant::All).0,
        p,
        s,
        2e-8,
    );
    // the tangent points are tangent: (T − P) ⟂ the normal A T
    let path = ellipsoid_path(THORAX_CASES[0].0, THORAX_CASES[0].1, THORAX).unwrap();
    let (t, p) = (path.points[0], THORAX_CASES[0].0);
    let c: f64 = (0..3)
        .map(|i| (t[i] - p[i]) * t[i] / THORAX[i].powi(2))
        .sum();
    close(c, 0.0, 1e-12, "tangency at P's side");
    // points evenly spaced along the surface and on it
    for x in path.points {
        let f: f64 = (0..3).map(|i| (x[i] / THORAX[i]).powi(2)).sum();
        close(f, 1.0, 1e-12, "on the surface");
    }
}

/// Moving S so that the segment goes from missing the ellipsoid to crossing it: the length
/// and its derivative are continuous where the path starts touching (C¹).
#[test]
fn ellipsoid_length_and_slope_are_continuous_at_first_contact() {
    let p = [0.05, 0.25, -0.08];
    let len = |y: f64| {
        let s = [Dual64::from(0.2), Dual64::new(y, 1.0), Dual64::from(0.05)];
        ellipsoid(d(p), s, THORAX, Quadrant::All)
    };
    // bisection on whether it wraps: wraps at lo, misses at hi
    let (lo, hi) = common::bisect(-0.3, 0.3, |y| len(y).1.wraps());
    for delta in [1e-3, 1e-4, 1e-5, 1e-6] {
        let (a, b) = (len(lo - delta).0, len(hi + delta).0);
        let (ls, rs) = (
            ellipsoid_path(p, [0.2, lo - delta, 0.05], THORAX).unwrap(),
            dist(p, [0.2, hi + delta, 0.05]),
        );
        assert!(ls.surface_length > 0.0);
        // values: the jump is the slope times 2δ at most, plus the wrap's O(δ²) excess
        assert!(
            (a.re - b.re).abs() < 2.0 * delta,
            "value jump {}",
            a.re - rs
        );
        assert!(
            (a.eps - b.eps).abs() < 50.0 * delta,
            "slope jump {} at δ = {delta}",
            a.eps - b.eps
        );
    }
    // and right at contact the solve stays finite
    for delta in [1e-8, 1e-10, 1e-12] {
        let (l, _) = len(lo - delta);
        assert!(
            l.re.is_finite() && l.eps.is_finite(),
            "{l:?} at δ = {delta}"
        );
        close(
            l.re,
            len(hi + delta).0.re,
            2.0 * delta + 1e-13,
            "value at contact",
        );
    }
    // just after contact the excess over the straight line is second order
    let s = [0.2, lo - 1e-4, 0.05];
    let excess = ellipsoid(d(p), d(s), THORAX, Quadrant::All).0.re - dist(p, s);
    assert!(excess > 0.0 && excess < 1e-7, "{excess}");
}

// ---------------------------------------------------------------------------------------
// The DAS3 model
// ---------------------------------------------------------------------------------------

/// The serratus anterior wraps over the thorax ellipsoid; its moment arms are the
/// derivatives of its lengths (dual numbers against central differences) at mid-range, where
/// all twelve elements wrap, and at the equilibrium, where serr_ant10–12 pass outside it
/// (straight) and the others wrap.
#[test]
fn serratus_anterior_over_the_thorax() {
    let s = shoulder();
    let thorax = s.wraps.iter().position(|w| w.name == "serr_ant").unwrap();
    let serratus: Vec<usize> = (0..s.elements.len())
        .filter(|&i| s.elements[i].wraps == [thorax])
        .collect();
    assert_eq!(serratus.len(), 12);
    let straight = |q: &[f64], i: usize| {
        let k = s.kinematics(q);
        let e = &s.elements[i];
        let a = s.tree.position(&k, e.path[0].0, e.path[0].1);
        let b = s.tree.position(&k, e.path[1].0, e.path[1].1);
        vec3::norm(vec3::sub(b, a))
    };
    let eq = das3_equilibrium();
    let mid = common::mid_range(&s);
    for (q, name) in [(&mid, "mid-range"), (&eq, "equilibrium")] {
        let (l, arms) = s.lengths_and_moment_arms(q);
        let h = 1e-6;
        for &i in &serratus {
            let e = &s.elements[i].name;
            let excess = l[i] - straight(q, i);
            let wraps = name == "mid-range"
                || !["serr_ant10", "serr_ant11", "serr_ant12"].contains(&e.as_str());
            if wraps {
                assert!(excess > 1e-6, "{e} at {name} wraps: {excess}");
            } else {
                close(excess, 0.0, 1e-15, &format!("{e} at {name} is straight"));
            }
            for j in 0..11 {
                let (mut qp, mut qm) = (q.clone(), q.clone());
                qp[j] += h;
                qm[j] -= h;
                let fd = -(s.element_length(&s.kinematics(&qp), i)
                    - s.element_length(&s.kinematics(&qm), i))
                    / (2.0 * h);
                close(
                    arms[i][j],
                    fd,
                    1e-8,
                    &format!("{e} / {} at {name}", s.coordinates[j].name),
                );
            }
        }
    }
}

/// On a path with a via point a wrap object wraps one segment only (OpenSim's
/// `applyWrapObjects`): pron_teres_1's first segment crosses the ulna_radius cylinder; its
/// second would be forced round it (about 340°) if wrapped on its own, and stays straight.
#[test]
fn via_point_paths_wrap_one_segment_per_object() {
    let s = shoulder();
    let i = s
        .elements
        .iter()
        .position(|e| e.name == "pron_teres_1")
        .unwrap();
    let e = &s.elements[i];
    assert_eq!(e.path.len(), 3);
    let o = &s.wraps[e.wraps[0]];
    assert_eq!(
        (o.name.as_str(), o.quadrant.as_str()),
        ("ulna_radius", "-x")
    );
    let q = common::mid_range(&s);
    let k = s.kinematics(&q);
    let pts: Vec<[f64; 3]> = e
        .path
        .iter()
        .map(|(b, p)| s.tree.position(&k, *b, *p))
        .collect();
    let to_wrap = |x: [f64; 3]| {
        let local = vec3::mul_t(&k.rot[o.body], vec3::sub(x, k.origin[o.body]));
        let rel = [0, 1, 2].map(|j| local[j] - o.centre[j]);
        [0, 1, 2].map(|j| (0..3).map(|m| rel[m] * o.frame[m][j]).sum::<f64>())
    };
    let seg = |j: usize| {
        cylinder(
            to_wrap(pts[j]),
            to_wrap(pts[j + 1]),
            o.radii[0],
            o.length.unwrap(),
            quadrant(&o.quadrant),
        )
    };
    let ((l0, a0), (l1, a1)) = (seg(0), seg(1));
    assert_eq!((a0, a1), (WrapAction::Mandatory, WrapAction::Forced));
    assert!(
        l1 - dist(pts[1], pts[2]) > 0.03,
        "the forced wrap would add centimetres"
    );
    close(
        s.element_length(&k, i),
        l0 + dist(pts[1], pts[2]),
        1e-15,
        "first segment wrapped, second straight",
    );
}

/// OpenSim's forced wraps over DAS3's forearm cylinders change the PS_y moment arms at
/// mid-range to DAS3's own (VALIDATION.md §1: pron_quad_3 8.7, supinator_1 −17.3 mm), and the
/// elements with the largest PS_y moment arms are those two, as in DAS3's table.
#[test]
fn forearm_moment_arms_follow_the_forced_wraps() {
    let s = shoulder();
    let q = common::mid_range(&s);
    let (_, arms) = s.lengths_and_moment_arms(&q);
    let j = s.coordinates.iter().position(|c| c.name == "PS_y").unwrap();
    let (mut imax, mut imin) = (0, 0);
    for i in 0..arms.len() {
        if arms[i][j] > arms[imax][j] {
            imax = i;
        }
        if arms[i][j] < arms[imin][j] {
            imin = i;
        }
    }
    assert_eq!(s.elements[imax].name, "pron_quad_3");
    assert_eq!(s.elements[imin].name, "supinator_1");
    close(arms[imax][j] * 1000.0, 8.7, 1.0, "pron_quad_3");
    close(arms[imin][j] * 1000.0, -17.3, 1.0, "supinator_1");
}
