//! Muscle wrapping over spheres, cylinders and ellipsoids with OpenSim's semantics: the
//! length of a path segment P → S around the object, its tangent points, and what the
//! object did to it, generic over dual numbers. [`path`] applies a path's wrap objects in
//! turn as OpenSim's `GeometryPath` does.
//!
//! Points are given in the wrap object's frame (centre at the origin; a cylinder's axis is +z,
//! an ellipsoid's radii are along x, y and z). The semantics follow OpenSim 4.6's `wrapLine`
//! of `OpenSim/Simulation/Wrap/WrapSphere.cpp`, `WrapCylinder.cpp` and `WrapEllipsoid.cpp`,
//! checked against OpenSim's own numbers for its six test models (tests/osim_wrap.rs):
//!
//! * the sphere: tangent points and great circle in the plane of P, S and the centre (the
//!   shortest path, as OpenSim's);
//! * the cylinder ([`cylinder_wrap`]): OpenSim's tangent points, which are not the shortest
//!   helix's when P and S are at different heights along the axis (OpenSim moves the
//!   tangent candidates at P's and S's heights onto the plane through P, S and an "apex"
//!   point; on a path with several wrap objects it then slides them along the axis until the
//!   tangents meet the helix within 0.1°), and the helix between them;
//! * the ellipsoid: OpenSim's path in a wrapping plane ([`ellipsoid_plane_wrap`], see
//!   [`plane`]), or the shortest path over it ([`ellipsoid`], [`ellipsoid_wrap`]: exact
//!   lengths from a small Newton solve instead of OpenSim's planar approximation).
//!
//! # When a segment wraps ([`WrapAction`])
//!
//! * An end point inside the object (radial distance below the radius, ellipsoid function
//!   below 0): no wrap, the segment stays straight ([`WrapAction::Inside`]).
//! * Without a quadrant (`all`), and for every sphere and ellipsoid: the segment wraps when
//!   the straight segment crosses the object, the short way round unless a quadrant says
//!   otherwise (below). OpenSim calls that mandatory ([`WrapAction::Mandatory`]) for
//!   cylinders and ellipsoids, but for a sphere only with a quadrant and an end point on its
//!   active side: otherwise a sphere's wrap is [`WrapAction::Forced`], and on a path of
//!   several segments the crossing segment whose length grows least gets it (not the first).
//! * A cylinder with a quadrant (`-x`, `y`, ...; "active" is the side where that coordinate
//!   has the quadrant's sign, 0 counting as +):
//!   * P or S active: mandatory when the segment crosses the cylinder; when it misses, forced
//!     if P and S are on different sides and the line's closest point to the axis is on the
//!     inactive side, else straight;
//!   * both inactive: always forced, crossing or not.
//!
//!   The direction round the axis comes from OpenSim's four tangent-point candidates (each
//!   point's counter-clockwise and clockwise one): if exactly one of P's is active the path
//!   leaves from it; otherwise, if S's clockwise-path arrival point is active the path goes
//!   clockwise, else (P's both active, or S's other point active) counter-clockwise, and with
//!   none of the four active the direction whose tangent points are further apart. The helix
//!   then turns by the angle from r1 to r2 in [0, π], or the long way round, 2π minus that,
//!   for OpenSim's "long wrap" (the tangent directions (r1 − P) + (r2 − S) pointing away
//!   from the tangent points' side). OpenSim's own long turn is 2π − θ with θ the signed
//!   angle, more than a full turn when θ < 0; that is kept only on request
//!   ([`CylinderTangents::OpenSim`]).
//! * A finite cylinder: no wrap when both tangent points lie beyond its ends (|z| > length/2).
//! * A sphere with a quadrant: only a segment that crosses the sphere wraps (OpenSim tests the
//!   crossing before the quadrant). With both ends active it wraps the short way; otherwise
//!   it goes the far way round the great circle of P, S and the centre when the far side's
//!   tangent directions (r₁ − P) + (r₂ − S) point to the active side, as OpenSim's test does.
//!   OpenSim's arc length there can come out negative (`angle = -(2π - angle)`); we return
//!   the geometric one. None of the six OpenSim models has a sphere with a quadrant.
//! * An ellipsoid with a quadrant: OpenSim mirrors its wrapping plane's point onto the active
//!   side ([`plane`]). The shortest path ([`ellipsoid_wrap`]) is instead not applied when its
//!   middle lies on the inactive side.
//! * A path of several segments: OpenSim wraps one segment per wrap object, the first that
//!   wraps mandatorily, else the forced one that lengthens its segment least ([`path`], and
//!   `Shoulder::segment_length`).
//!
//! # Smoothness
//!
//! Over a sphere, and with [`ellipsoid_wrap`], the wrapped length is the shortest path: a
//! tangent from P, a geodesic on the surface (a great circle, a geodesic of the ellipsoid)
//! and a tangent to S. Over a cylinder it is OpenSim's path, a helix between OpenSim's
//! tangent points (the shortest path when P and S are at one height along the axis, and
//! slightly longer otherwise); over an ellipsoid with [`ellipsoid_plane_wrap`] OpenSim's
//! plane path. Where a mandatory wrap starts (the straight segment first touches the object) the wrapped length equals |P−S|
//! with the same first derivative: the length is C¹ there, and smooth inside each case. It is
//! discontinuous where OpenSim's own semantics are: where a forced wrap starts or stops (the
//! path jumps between the straight line and a wrap round the active side), where the quadrant
//! logic switches the direction round a cylinder or starts a mandatory wrap the long way, at
//! a finite cylinder's ends, where an end point enters the object (the path jumps to the
//! straight line through it), for the sphere's far-side wraps, and where a path of several
//! segments moves a wrap from one segment to another. Without a quadrant the derivative has
//! a kink where the line passes through the axis or centre (both ways round are equally long
//! there).
//!
//! # The ellipsoid
//!
//! [`ellipsoid_path`] solves for the shortest path in f64. In the coordinates u = x/a the
//! ellipsoid is the unit sphere, and tangency and crossing are affine invariants: the segment
//! crosses the ellipsoid exactly when it crosses the sphere there, and the lines from P that
//! touch the surface touch it on a "horizon" ellipse. The unknowns are one angle on P's
//! horizon and one on S's (the tangent points) and the four surface points between them
//! (two tangent coordinates each). The surface part's length is √(K·Σgᵢ²) over its K = 5
//! pieces, where gᵢ is the chord corrected to the arc of the normal section,
//! c·(1 + (κc)²/24 + 3(κc)⁴/640 + …) with κ the normal curvature along the chord (exact
//! for a sphere to O(c¹¹)); by Cauchy–Schwarz √(K·Σgᵢ²) ≥ Σgᵢ with equality for equal
//! pieces, so the minimum spaces the points evenly and is the (discretised) geodesic. Newton
//! steps on the block-tridiagonal-plus-rank-one Hessian, with a backtracking line search far
//! from the solution, converge quadratically from the affine image of the sphere's great
//! circle: 3–5 steps for the DAS3 serratus anterior. Against the geodesic the discretisation
//! error is below 2e-6 m there (below 1e-10 of the length for a sphere); it is smooth in P
//! and S.
//!
//! [`ellipsoid`] then evaluates the length in the dual type with the solved points held
//! fixed, plus the tangency constraints times their multipliers (zero in value): by the
//! envelope theorem this is the exact first derivative of the computed length with respect
//! to P and S (central differences agree to 1e-10). Second derivatives (as a Hessian would
//! need) are approximate: they miss the motion of the tangent points. Where the path starts
//! touching, the solved arc shrinks to a point and the length to |P − S| with the same
//! first derivative (C¹).

pub mod path;
pub mod plane;

pub use plane::{ellipsoid_plane_wrap, PlaneMethod};

use super::vec3;
use num_dual::DualNum;
use std::f64::consts::PI;

/// A quadrant constraint: the axis (0, 1, 2) and its sign, or none (`all`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Quadrant {
    /// Either side.
    All,
    /// Only the side where the given coordinate has the given sign.
    Side {
        /// 0 = x, 1 = y, 2 = z.
        axis: usize,
        /// +1 or −1.
        sign: f64,
    },
}

impl Quadrant {
    /// Parses `all`, `x`, `-x`, `+y`, ... (OpenSim also writes the axes in capitals).
    pub fn parse(s: &str) -> Option<Quadrant> {
        let s = s.trim();
        if s.eq_ignore_ascii_case("all") {
            return Some(Quadrant::All);
        }
        let (sign, axis) = match s.strip_prefix('-') {
            Some(a) => (-1.0, a),
            None => (1.0, s.strip_prefix('+').unwrap_or(s)),
        };
        let axis = match axis {
            "x" | "X" => 0,
            "y" | "Y" => 1,
            "z" | "Z" => 2,
            _ => return None,
        };
        Some(Quadrant::Side { axis, sign })
    }

    /// Whether a coordinate along the quadrant's axis is on the active side (OpenSim's
    /// `DSIGN(v) == wrapSign`, with 0 counting as positive); always for `all`.
    fn active(self, v: &[f64; 3]) -> bool {
        match self {
            Quadrant::All => true,
            Quadrant::Side { axis, sign } => (if v[axis] >= 0.0 { 1.0 } else { -1.0 }) == sign,
        }
    }
}

/// What a wrap object did to a segment (OpenSim's `WrapObject::WrapAction`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WrapAction {
    /// Straight: the segment misses the object, or a quadrant or a cylinder's ends rule the
    /// wrap out (`noWrap`).
    NoWrap,
    /// Straight: an end point is inside the object (`insideRadius`).
    Inside,
    /// Wrapped round a quadrant's active side although the straight segment misses the
    /// object (`wrapped`). On a path with several segments OpenSim applies it to the segment
    /// whose length grows least, unless another segment wraps mandatorily.
    Forced,
    /// Wrapped because the straight segment crosses the object (`mandatoryWrap`).
    Mandatory,
}

impl WrapAction {
    /// Whether the segment wraps (forced or mandatory).
    pub fn wraps(self) -> bool {
        matches!(self, WrapAction::Forced | WrapAction::Mandatory)
    }
}

fn re3<D: DualNum<Primitive = f64> + Copy>(v: &[D; 3]) -> [f64; 3] {
    [v[0].re(), v[1].re(), v[2].re()]
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn norm<D: DualNum<Primitive = f64> + Copy>(v: &[D]) -> D {
    v.iter().fold(D::zero(), |s, x| s + *x * *x).sqrt()
}

fn distance<D: DualNum<Primitive = f64> + Copy>(p: &[D; 3], s: &[D; 3]) -> D {
    norm(&[s[0] - p[0], s[1] - p[1], s[2] - p[2]])
}

/// A wrapped segment in the wrap object's frame: the tangent points where the path meets and
/// leaves the surface (OpenSim's `r1`, `r2`) and the length on the surface between them
/// (OpenSim's `wrap_path_length`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tangents<D> {
    /// Where the path from P meets the surface.
    pub r1: [D; 3],
    /// Where the path leaves the surface towards S.
    pub r2: [D; 3],
    /// The length on the surface from r1 to r2.
    pub surface: D,
}

impl<D: DualNum<Primitive = f64> + Copy> Tangents<D> {
    /// The wrapped segment's length: |P − r1| + surface + |r2 − S|.
    pub fn length(&self, p: &[D; 3], s: &[D; 3]) -> D {
        distance(p, &self.r1) + self.surface + distance(&self.r2, s)
    }
}

/// A segment's length and action from what a wrap function returned.
fn length_of<D: DualNum<Primitive = f64> + Copy>(
    p: &[D; 3],
    s: &[D; 3],
    w: (WrapAction, Option<Tangents<D>>),
) -> (D, WrapAction) {
    match w.1 {
        Some(t) => (t.length(p, s), w.0),
        None => (distance(p, s), w.0),
    }
}

/// Length of the path P → S over a sphere of radius `r` at the origin, and what the sphere did
/// ([`sphere_wrap`]).
pub fn sphere<D: DualNum<Primitive = f64> + Copy>(
    p: [D; 3],
    s: [D; 3],
    r: f64,
    q: Quadrant,
) -> (D, WrapAction) {
    length_of(&p, &s, sphere_wrap(p, s, r, q))
}

/// The path P → S over a sphere of radius `r` at the origin: what the sphere did and, when it
/// wraps, the tangent points and the great-circle arc between them in the plane of P, S and
/// the centre (OpenSim's construction, which is the shortest path).
pub fn sphere_wrap<D: DualNum<Primitive = f64> + Copy>(
    p: [D; 3],
    s: [D; 3],
    r: f64,
    q: Quadrant,
) -> (WrapAction, Option<Tangents<D>>) {
    let (pr, sr) = (re3(&p), re3(&s));
    let (np, ns) = (dot(&pr, &pr).sqrt(), dot(&sr, &sr).sqrt());
    if np < r || ns < r {
        return (WrapAction::Inside, None);
    }
    // OpenSim tests the crossing first: both intersections of the line inside the segment
    let ri = [0, 1, 2].map(|i| pr[i] - sr[i]);
    let (a, b, c) = (dot(&ri, &ri), 2.0 * dot(&sr, &ri), ns * ns - r * r);
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return (WrapAction::NoWrap, None);
    }
    let (l1, l2) = (
        (-b + disc.sqrt()) / (2.0 * a),
        (-b - disc.sqrt()) / (2.0 * a),
    );
    if !(0.0 < l1 && l1 < 1.0 && 0.0 < l2 && l2 < 1.0) {
        return (WrapAction::NoWrap, None);
    }
    // the plane of P, S and the centre: e1 along P, e2 towards S
    let npd = vec3::norm(p);
    let e1 = p.map(|x| x / npd);
    let along = vec3::dot(s, e1);
    let mut w = [0, 1, 2].map(|i| s[i] - e1[i] * along);
    if vec3::norm(w).re() < 1e-12 * ns {
        // P, centre and S in line (OpenSim reuses the previous wrap's plane): any plane
        let k = if pr[0].abs() < 0.6 * np { 0 } else { 1 };
        w = [0, 1, 2].map(|i| D::from(if i == k { 1.0 } else { 0.0 }) - e1[i] * e1[k]);
    }
    let nw = vec3::norm(w);
    let e2 = w.map(|x| x / nw);
    let theta = vec3::dot(s, e2).atan2(vec3::dot(s, e1));
    let (al, be) = (
        (D::from(r) / npd).acos(),
        (D::from(r) / vec3::norm(s)).acos(),
    );
    let at = |ang: D| [0, 1, 2].map(|i| (e1[i] * ang.cos() + e2[i] * ang.sin()) * r);
    let near = Tangents {
        r1: at(al),
        r2: at(theta - be),
        surface: (theta - al - be) * r,
    };
    // OpenSim calls a sphere's wrap mandatory only with a quadrant and an end point on its
    // active side: without a quadrant every crossing segment of a path is a candidate and
    // the one whose length grows least is wrapped
    let action = match q {
        Quadrant::Side { .. } if q.active(&pr) || q.active(&sr) => WrapAction::Mandatory,
        _ => WrapAction::Forced,
    };
    if q.active(&pr) && q.active(&sr) {
        return (action, Some(near));
    }
    // OpenSim's constrained choice: the far side's tangent points (away from the other
    // point), kept if their tangent directions (r1 − P) + (r2 − S) point to the active side
    let far = Tangents {
        r1: at(-al),
        r2: at(theta + be),
        surface: (D::from(2.0 * PI) - theta - al - be) * r,
    };
    let sum = [0, 1, 2].map(|i| (far.r1[i] - p[i] + far.r2[i] - s[i]).re());
    let use_far = match q {
        Quadrant::All => false,
        Quadrant::Side { axis, sign } => sum[axis] * sign >= 0.0,
    };
    (action, Some(if use_far { far } else { near }))
}

/// Length of the path P → S over a cylinder of radius `r` and length `length` (centred, axis
/// z; `f64::INFINITY` for an infinite one), and what the cylinder did, with OpenSim's tangent
/// points for a path with this one wrap object ([`cylinder_wrap`]).
pub fn cylinder<D: DualNum<Primitive = f64> + Copy>(
    p: [D; 3],
    s: [D; 3],
    r: f64,
    length: f64,
    q: Quadrant,
) -> (D, WrapAction) {
    length_of(
        &p,
        &s,
        cylinder_wrap(
            p,
            s,
            r,
            length,
            q,
            CylinderTangents::OpenSim {
                single: true,
                long_turn_as_opensim: false,
            },
        ),
    )
}

/// Which of OpenSim's tangent-point candidates a cylinder wrap uses (`a` counter-clockwise,
/// `b` clockwise of the point) and its flags.
struct CylinderChoice {
    /// r1 is P's counter-clockwise candidate (and then r2 is S's clockwise one) or not.
    ccw: bool,
    /// OpenSim's `far_side_wrap`: the apex is taken on the far side of the axis.
    far_side: bool,
    /// OpenSim's `long_wrap`: the arc is 2π minus the angle from r1 to r2.
    long: bool,
}

/// OpenSim's choice among the four candidates with a quadrant (`WrapCylinder::wrapLine`).
fn cylinder_choice(q: Quadrant, pr: &[f64; 3], sr: &[f64; 3], r: f64) -> CylinderChoice {
    let (dp, ds) = (pr[0].hypot(pr[1]), sr[0].hypot(sr[1]));
    let (a1, a2) = (pr[1].atan2(pr[0]), sr[1].atan2(sr[0]));
    let (al1, al2) = ((r / dp).acos(), (r / ds).acos());
    let tp = |ang: f64, z: f64| [r * ang.cos(), r * ang.sin(), z];
    let (r1a, r1b) = (tp(a1 + al1, pr[2]), tp(a1 - al1, pr[2]));
    let (r2a, r2b) = (tp(a2 + al2, sr[2]), tp(a2 - al2, sr[2]));
    let angle = |u: &[f64; 3], v: &[f64; 3]| {
        ((u[0] * v[0] + u[1] * v[1]) / (r * r))
            .clamp(-1.0, 1.0)
            .acos()
    };
    let (alpha, beta) = (angle(&r1a, &r2b), angle(&r1b, &r2a));
    let act = |v: &[f64; 3]| q.active(v);
    // (r1 = r1a and r2 = r2b, far side)
    let (ccw, far_side) = match (act(&r1a), act(&r1b)) {
        (true, true) if act(&r2a) => (false, alpha <= beta),
        (true, true) | (true, false) => (true, alpha > beta),
        (false, true) => (false, alpha <= beta),
        (false, false) if act(&r2a) => (false, alpha <= beta),
        (false, false) if act(&r2b) => (true, alpha > beta),
        (false, false) => (alpha > beta, true),
    };
    let (r1, r2) = if ccw { (r1a, r2b) } else { (r1b, r2a) };
    // a long wrap when the tangent directions point away from the tangent points' side
    let musc = [0, 1, 2].map(|i| (r1[i] - pr[i]) + (r2[i] - sr[i]));
    let rad = [r1[0] + r2[0], r1[1] + r2[1]];
    let long = rad[0] * musc[0] + rad[1] * musc[1] < 0.0;
    CylinderChoice {
        ccw,
        far_side,
        long,
    }
}

/// How the tangent points of a cylinder wrap are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CylinderTangents {
    /// OpenSim's construction (`WrapCylinder::wrapLine`): the candidates at P's and S's
    /// heights, moved along the axis onto the plane through P, S and an apex point on the
    /// surface. With `single` (the path has no other wrap object) that is all, as in
    /// OpenSim; otherwise OpenSim slides them along the axis until the tangents meet the
    /// helix within 0.1° (`_adjust_tangent_point`), done here too.
    OpenSim {
        /// Whether the path has no other wrap object.
        single: bool,
        /// OpenSim's turn for a long wrap: 2π − θ with θ the signed angle from r1 to r2 in
        /// (−π, π], which is more than a full turn when θ < 0 (OpenSim's path then winds
        /// round the cylinder past r2 and on to it again). False: the long way from r1 to r2,
        /// 2π − |θ|. Only for reproducing OpenSim's numbers (das3 `pron_quad_3` is 43.7 mm
        /// longer for it in one of the reference states).
        long_turn_as_opensim: bool,
    },
    /// The shortest path for OpenSim's side and turn (the long way 2π − |θ|): the tangent
    /// points at the heights where the unrolled straight line from P to S meets them.
    Shortest,
}

/// The path P → S over a cylinder of radius `r` and length `length` (centred, axis z): what
/// the cylinder did and, when it wraps, the tangent points (found as `tangents` says) and the
/// helix between them. The side, the direction and the turn are OpenSim's (see the module
/// documentation).
pub fn cylinder_wrap<D: DualNum<Primitive = f64> + Copy>(
    p: [D; 3],
    s: [D; 3],
    r: f64,
    length: f64,
    q: Quadrant,
    tangents: CylinderTangents,
) -> (WrapAction, Option<Tangents<D>>) {
    let (pr, sr) = (re3(&p), re3(&s));
    let (dp, ds) = (pr[0].hypot(pr[1]), sr[0].hypot(sr[1]));
    if dp < r || ds < r {
        return (WrapAction::Inside, None);
    }
    // the muscle line's closest point to the axis
    let d = [sr[0] - pr[0], sr[1] - pr[1]];
    let dd = d[0] * d[0] + d[1] * d[1];
    if dd == 0.0 {
        return (WrapAction::NoWrap, None); // parallel to the axis
    }
    let t = -(pr[0] * d[0] + pr[1] * d[1]) / dd;
    let near = [
        pr[0] + t * d[0],
        pr[1] + t * d[1],
        pr[2] + t * (sr[2] - pr[2]),
    ];
    let crosses = near[0] * near[0] + near[1] * near[1] < r * r && t > 0.0 && t < 1.0;
    let choice = match q {
        Quadrant::All => {
            if !crosses {
                return (WrapAction::NoWrap, None);
            }
            // the candidates closest in angle: the short way round
            let (a1, a2) = (pr[1].atan2(pr[0]), sr[1].atan2(sr[0]));
            CylinderChoice {
                ccw: (a2 - a1).rem_euclid(2.0 * PI) <= PI,
                far_side: false,
                long: false,
            }
        }
        Quadrant::Side { .. } => {
            if (q.active(&pr) || q.active(&sr))
                && !crosses
                && (q.active(&pr) == q.active(&sr) || q.active(&near))
            {
                return (WrapAction::NoWrap, None);
            }
            cylinder_choice(q, &pr, &sr, r)
        }
    };
    // with a quadrant and both points inactive OpenSim never calls it mandatory
    let action = if crosses && (q == Quadrant::All || q.active(&pr) || q.active(&sr)) {
        WrapAction::Mandatory
    } else {
        WrapAction::Forced
    };
    let (c1, c2) = cylinder_candidates(&p, &s, r, choice.ccw);
    let (single, as_opensim) = match tangents {
        CylinderTangents::OpenSim {
            single,
            long_turn_as_opensim,
        } => (single, long_turn_as_opensim),
        CylinderTangents::Shortest => {
            return match shortest_helix(&p, &s, r, length, c1, c2, choice.long) {
                Some(t) => (action, Some(t)),
                None => (WrapAction::NoWrap, None),
            }
        }
    };
    let (mut r1, mut r2) = slide_to_apex_plane(&p, &s, r, &choice, c1, c2);
    // both tangent points beyond the cylinder's ends: no wrap
    let h = 0.5 * length;
    if r1[2].re().abs() > h && r2[2].re().abs() > h {
        return (WrapAction::NoWrap, None);
    }
    let turn = |r1: &[D; 3], r2: &[D; 3]| helix_turn(r1, r2, choice.long, as_opensim);
    let helix = |r1: &[D; 3], r2: &[D; 3]| {
        let x = turn(r1, r2) * r;
        let y = r2[2] - r1[2];
        (x * x + y * y).sqrt()
    };
    let mut surface = helix(&r1, &r2);
    if !single {
        for _ in 0..100 {
            let n = (surface.re() / 0.002) as usize;
            if n < 2 {
                break;
            }
            let f = 1.0 / n as f64;
            let (angle, rise) = (turn(&r1, &r2), r2[2] - r1[2]);
            let w1 = helix_point(&r1, angle * f, rise * f);
            let m1 = adjust_tangent(&p, &mut r1, &w1);
            // OpenSim turns the (already moved) r1 for S's end, with the old angle and rise
            let w2 = helix_point(&r1, angle * (1.0 - f), rise * (1.0 - f));
            let m2 = adjust_tangent(&s, &mut r2, &w2);
            if !(m1 || m2) {
                break;
            }
            surface = helix(&r1, &r2);
        }
    }
    (action, Some(Tangents { r1, r2, surface }))
}

/// The helix's signed turn from r1 to r2 about +z (OpenSim's `_make_spiral_path`): the
/// signed angle θ ∈ (−π, π] from r1 to r2, or for a long wrap the other way round,
/// −(2π − θ) for θ ≥ 0 and 2π + θ for θ < 0; with `as_opensim` −(2π − θ) always (more than
/// a full turn for θ < 0, see [`CylinderTangents::OpenSim`]).
fn helix_turn<D: DualNum<Primitive = f64> + Copy>(
    r1: &[D; 3],
    r2: &[D; 3],
    long: bool,
    as_opensim: bool,
) -> D {
    let theta = (r1[0] * r2[1] - r1[1] * r2[0]).atan2(r1[0] * r2[0] + r1[1] * r2[1]);
    let full = D::from(2.0 * PI);
    match (long, as_opensim || theta.re() >= 0.0) {
        (false, _) => theta,
        (true, true) => theta - full,
        (true, false) => theta + full,
    }
}

/// r1 turned by `angle` about +z and raised by `rise`.
fn helix_point<D: DualNum<Primitive = f64> + Copy>(r1: &[D; 3], angle: D, rise: D) -> [D; 3] {
    let (c, s) = (angle.cos(), angle.sin());
    [r1[0] * c - r1[1] * s, r1[0] * s + r1[1] * c, r1[2] + rise]
}

/// OpenSim's `_adjust_tangent_point`: if the tangent P → r1 and the helix's first piece
/// r1 → w1 make angles with the axis that differ by more than 0.1°, move r1 along the axis
/// 1.5 times towards where the line P → w1 meets r1's axial line. Returns whether it moved.
fn adjust_tangent<D: DualNum<Primitive = f64> + Copy>(
    p: &[D; 3],
    r1: &mut [D; 3],
    w1: &[D; 3],
) -> bool {
    let axis_angle = |a: &[D; 3], b: &[D; 3]| {
        let v = vec3::sub(*b, *a);
        (v[2] / vec3::norm(v)).re().clamp(-1.0, 1.0).acos()
    };
    if (axis_angle(p, r1) - axis_angle(r1, w1)).abs() <= 0.1 * PI / 180.0 {
        return false;
    }
    // the line P → w1 in the vertical plane through r1's axial line: where it crosses that
    // line, by the horizontal distances of P and w1 from it (the closest points of the two
    // lines, as OpenSim's IntersectLines gives them)
    let hd = |a: &[D; 3]| {
        let (x, y) = (a[0] - r1[0], a[1] - r1[1]);
        (x, y)
    };
    let ((px, py), (wx, wy)) = (hd(p), hd(w1));
    let (ux, uy, uz) = (wx - px, wy - py, w1[2] - p[2]);
    let den = ux * ux + uy * uy;
    if den.re() == 0.0 {
        return false;
    }
    let t = -(px * ux + py * uy) / den;
    let z = p[2] + uz * t;
    r1[2] += (z - r1[2]) * 1.5;
    true
}

/// OpenSim's tangent-point candidates in the chosen direction, at P's and S's heights: P's
/// counter-clockwise one and S's clockwise one for `ccw`, else the other two.
fn cylinder_candidates<D: DualNum<Primitive = f64> + Copy>(
    p: &[D; 3],
    s: &[D; 3],
    r: f64,
    ccw: bool,
) -> ([D; 3], [D; 3]) {
    let sign = if ccw { 1.0 } else { -1.0 };
    let cand = |x: &[D; 3], sgn: f64| {
        let ang = x[1].atan2(x[0]) + (D::from(r) / norm(&x[..2])).acos() * sgn;
        [ang.cos() * r, ang.sin() * r, x[2]]
    };
    (cand(p, sign), cand(s, -sign))
}

/// The shortest path over the cylinder with the candidates' angles and the turn from r1 to r2
/// ([`helix_turn`]): tangent points at the heights where the unrolled straight line from P
/// to S meets them; `None` when both lie beyond the ends.
fn shortest_helix<D: DualNum<Primitive = f64> + Copy>(
    p: &[D; 3],
    s: &[D; 3],
    r: f64,
    length: f64,
    mut r1: [D; 3],
    mut r2: [D; 3],
    long: bool,
) -> Option<Tangents<D>> {
    let arc = helix_turn(&r1, &r2, long, false).abs() * r;
    let tangent = |x: &[D; 3]| {
        let d = norm(&x[..2]);
        (d * d - r * r).sqrt()
    };
    let (tp, ts) = (tangent(p), tangent(s));
    let unrolled = tp + ts + arc;
    let dz = s[2] - p[2];
    r1[2] = p[2] + dz * tp / unrolled;
    r2[2] = p[2] + dz * (tp + arc) / unrolled;
    let h = 0.5 * length;
    if r1[2].re().abs() > h && r2[2].re().abs() > h {
        return None;
    }
    let rise = r2[2] - r1[2];
    Some(Tangents {
        r1,
        r2,
        surface: (arc * arc + rise * rise).sqrt(),
    })
}

/// OpenSim's first tangent points: the candidates c1, c2 (at P's and S's heights), each moved
/// along the axis onto the plane through P, S and the apex (where the line from the muscle
/// line's point at the ratio of the radial distances meets the surface), if that keeps it
/// between the two heights.
fn slide_to_apex_plane<D: DualNum<Primitive = f64> + Copy>(
    p: &[D; 3],
    s: &[D; 3],
    r: f64,
    c: &CylinderChoice,
    c1: [D; 3],
    c2: [D; 3],
) -> ([D; 3], [D; 3]) {
    let (dp, ds) = (norm(&p[..2]), norm(&s[..2]));
    let (mut r1, mut r2) = (c1, c2);
    // the apex: on the surface, in the plane through the axis perpendicular to the plane of
    // P, S and the axis point at the height of the muscle line's point at t = dp / (dp + ds)
    let t = dp / (dp + ds);
    let mpt = [0, 1, 2].map(|i| p[i] + (s[i] - p[i]) * t);
    let axispt = [D::zero(), D::zero(), mpt[2]];
    let unit = |v: [D; 3]| {
        let n = vec3::norm(v);
        v.map(|x| x / n)
    };
    let l1 = unit(vec3::sub(*p, axispt));
    let l2 = unit(vec3::sub(*s, axispt));
    let n = unit(vec3::cross(l1, l2));
    let vert = unit([-n[1], n[0], D::zero()]); // z × n
    let apex1 = [vert[0] * r, vert[1] * r, axispt[2]];
    let apex2 = [-vert[0] * r, -vert[1] * r, axispt[2]];
    let d1 = vec3::norm(vec3::sub(mpt, apex1)).re();
    let d2 = vec3::norm(vec3::sub(mpt, apex2)).re();
    let apex = if (d1 < d2) != c.far_side {
        apex1
    } else {
        apex2
    };
    let u = unit(vec3::sub(*p, apex));
    let v = unit(vec3::sub(*s, apex));
    let pn = unit(vec3::cross(u, v));
    let dpl = -vec3::dot(*p, pn);
    let (zp, zs) = (p[2].re(), s[2].re());
    let slide = |rt: &mut [D; 3], own: f64, other: f64| {
        // the vertical line through the candidate, within ±10 of it, meets the plane
        if pn[2].re().abs() * 20.0 < 1e-5 {
            return;
        }
        let z = -(dpl + pn[0] * rt[0] + pn[1] * rt[1]) / pn[2];
        if (z.re() - rt[2].re()).abs() <= 10.0 && (z.re() - other).abs() < (own - other).abs() {
            rt[2] = z;
        }
    };
    slide(&mut r1, zp, zs);
    slide(&mut r2, zs, zp);
    (r1, r2)
}

/// Path points on the ellipsoid, both tangent points included.
pub const ELLIPSOID_POINTS: usize = 6;
const NP: usize = ELLIPSOID_POINTS;
const PIECES: f64 = (NP - 1) as f64;
/// A Newton step below this (m, rad) is taken without a line search and ends the iteration:
/// the remaining error is then of the order of its square.
const FINAL_STEP: f64 = 1e-6;
/// A Newton step below this is taken without a line search.
const TRUSTED_STEP: f64 = 1e-3;

/// The shortest path over an ellipsoid, solved in f64 (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct EllipsoidPath {
    /// The surface points, from P's tangent point to S's.
    pub points: [[f64; 3]; ELLIPSOID_POINTS],
    /// Length on the surface.
    pub surface_length: f64,
    /// Total length: the two tangents and the surface part.
    pub length: f64,
    /// Multipliers of the tangency constraints Pᵀ A x₁ = 1 and Sᵀ A x_N = 1 (A = diag(1/a²)).
    pub multipliers: [f64; 2],
    /// Newton iterations.
    pub iterations: usize,
}

/// The arc of a circle over its chord c, as a factor of c in ρ = (c/R)² (the series of
/// 2R asin(c/2R)/c to ρ⁴), and its first two derivatives.
fn arc_factor(rho: f64) -> (f64, f64, f64) {
    const C: [f64; 4] = [1.0 / 24.0, 3.0 / 640.0, 5.0 / 7168.0, 35.0 / 294912.0];
    (
        1.0 + rho * (C[0] + rho * (C[1] + rho * (C[2] + rho * C[3]))),
        C[0] + rho * (2.0 * C[1] + rho * (3.0 * C[2] + rho * 4.0 * C[3])),
        2.0 * C[1] + rho * (6.0 * C[2] + rho * 12.0 * C[3]),
    )
}

/// A piece of the surface path: the chord between two surface points corrected to the arc of
/// the normal section, c·F((κc)²) with κ = wᵀAw/c² · √(mᵀAm)/|Am| the normal curvature along
/// the chord w at its midpoint m (projected onto the surface).
struct Piece {
    /// The corrected length.
    g: f64,
    /// Its gradients with respect to the two ends.
    ga: [f64; 3],
    gb: [f64; 3],
    /// Its Hessian with respect to w = b − a (the midpoint's part, of relative size c/R,
    /// left out).
    hw: [[f64; 3]; 3],
}

fn arc_piece(xa: &[f64; 3], xb: &[f64; 3], ia2: &[f64; 3], hessian: bool) -> Piece {
    let w = [0, 1, 2].map(|i| xb[i] - xa[i]);
    let m = [0, 1, 2].map(|i| 0.5 * (xa[i] + xb[i]));
    let c2 = dot(&w, &w);
    let c = c2.sqrt();
    let aw = [0, 1, 2].map(|i| ia2[i] * w[i]);
    let am = [0, 1, 2].map(|i| ia2[i] * m[i]);
    let (qw, h, n2) = (dot(&w, &aw), dot(&m, &am), dot(&am, &am));
    let rho = qw * qw * h / (c2 * n2);
    let (f, f1, f2) = arc_factor(rho);
    let u = w.map(|x| x / c);
    // ∇ρ = ρ v (w and m parts)
    let v = [0, 1, 2].map(|i| 4.0 * aw[i] / qw - 2.0 * w[i] / c2);
    let vm = [0, 1, 2].map(|i| 2.0 * am[i] / h - 2.0 * ia2[i] * am[i] / n2);
    let mut ga = [0.0; 3];
    let mut gb = [0.0; 3];
    for i in 0..3 {
        let gw = u[i] * f + c * f1 * rho * v[i];
        let gm = c * f1 * rho * vm[i];
        ga[i] = -gw + 0.5 * gm;
        gb[i] = gw + 0.5 * gm;
    }
    // ∇²_w (c F(ρ)) = F (I − uuᵀ)/c + F' (u ∇ρᵀ + ∇ρ uᵀ) + c F'' ∇ρ∇ρᵀ + c F' ∇²ρ, with
    // ∇²ρ = ρ (v vᵀ + 4A/q − 8 Aw wᵀA/q² − 2I/c² + 4 w wᵀ/c⁴)
    let mut hw = [[0.0; 3]; 3];
    for i in 0..if hessian { 3 } else { 0 } {
        for j in 0..3 {
            let id = if i == j { 1.0 } else { 0.0 };
            let d2rho = rho
                * (v[i] * v[j] + 4.0 * id * ia2[i] / qw
                    - 8.0 * aw[i] * aw[j] / (qw * qw)
                    - 2.0 * id / c2
                    + 4.0 * w[i] * w[j] / (c2 * c2));
            hw[i][j] = f * (id - u[i] * u[j]) / c
                + f1 * rho * (u[i] * v[j] + v[i] * u[j])
                + c * f2 * rho * rho * v[i] * v[j]
                + c * f1 * d2rho;
        }
    }
    Piece {
        g: c * f,
        ga,
        gb,
        hw,
    }
}

/// The length of a chord corrected to its arc (the value of [`arc_piece`]).
fn arc_length(xa: &[f64; 3], xb: &[f64; 3], ia2: &[f64; 3]) -> f64 {
    let w = [0, 1, 2].map(|i| xb[i] - xa[i]);
    let m = [0, 1, 2].map(|i| 0.5 * (xa[i] + xb[i]));
    let c2 = dot(&w, &w);
    let (mut qw, mut h, mut n2) = (0.0, 0.0, 0.0);
    for i in 0..3 {
        qw += ia2[i] * w[i] * w[i];
        h += ia2[i] * m[i] * m[i];
        n2 += ia2[i] * ia2[i] * m[i] * m[i];
    }
    c2.sqrt() * arc_factor(qw * qw * h / (c2 * n2)).0
}

/// Everything that varies with the unknowns: the points and the horizon derivatives.
struct State {
    beta: f64,
    gamma: f64,
    x: [[f64; 3]; NP],
    /// dx₁/dβ, d²x₁/dβ², dx_N/dγ, d²x_N/dγ².
    ends: [[f64; 3]; 4],
}

/// The horizon of P in the unit-sphere coordinates u = x/a: the circle
/// cos α e₁ + sin α (cos β e₂ + sin β e₃) and its derivatives, mapped back by a.
fn horizon(
    a: &[f64; 3],
    c: f64,
    s: f64,
    e: [&[f64; 3]; 3],
    t: f64,
) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let (ct, st) = (t.cos(), t.sin());
    let x = [0, 1, 2].map(|i| a[i] * (c * e[0][i] + s * (ct * e[1][i] + st * e[2][i])));
    let d1 = [0, 1, 2].map(|i| a[i] * s * (-st * e[1][i] + ct * e[2][i]));
    let d2 = [0, 1, 2].map(|i| -a[i] * s * (ct * e[1][i] + st * e[2][i]));
    (x, d1, d2)
}

/// The shortest path from P to S over the ellipsoid with radii `a` (centre at the origin), or
/// `None` when the straight segment does not cross it or an end point is not outside it.
pub fn ellipsoid_path(p: [f64; 3], s: [f64; 3], a: [f64; 3]) -> Option<EllipsoidPath> {
    let ia2 = a.map(|r| 1.0 / (r * r));
    let (pu, su) = (
        [0, 1, 2].map(|i| p[i] / a[i]),
        [0, 1, 2].map(|i| s[i] / a[i]),
    );
    let (np, ns) = (dot(&pu, &pu).sqrt(), dot(&su, &su).sqrt());
    if np <= 1.0 || ns <= 1.0 {
        return None;
    }
    // frame of the plane of P, S and the centre in u = x/a, where the ellipsoid is the unit
    // sphere (tangency and crossing are affine invariants)
    let e1 = pu.map(|x| x / np);
    let w = [0, 1, 2].map(|i| su[i] - dot(&su, &e1) * e1[i]);
    let nw = dot(&w, &w).sqrt();
    let e2 = if nw > 1e-12 * ns {
        w.map(|x| x / nw)
    } else {
        // P, centre and S in line: any plane through them
        let k = if e1[0].abs() < 0.6 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let v = [0, 1, 2].map(|i| k[i] - dot(&k, &e1) * e1[i]);
        let nv = dot(&v, &v).sqrt();
        v.map(|x| x / nv)
    };
    let e3 = [
        e1[1] * e2[2] - e1[2] * e2[1],
        e1[2] * e2[0] - e1[0] * e2[2],
        e1[0] * e2[1] - e1[1] * e2[0],
    ];
    let theta = dot(&su, &e2).atan2(dot(&su, &e1));
    let (ap, as_) = ((1.0 / np).acos(), (1.0 / ns).acos());
    if theta - ap - as_ <= 1e-9 {
        // missing, or touching so lightly that the wrap's excess over the straight segment
        // (of the order of the arc angle cubed) is below rounding
        return None;
    }
    let g1 = [0, 1, 2].map(|i| theta.cos() * e1[i] + theta.sin() * e2[i]);
    let g2m = [0, 1, 2].map(|i| theta.sin() * e1[i] - theta.cos() * e2[i]); // −dg1/dθ
    let hp = |b: f64| horizon(&a, ap.cos(), ap.sin(), [&e1, &e2, &e3], b);
    let hs = |c: f64| horizon(&a, as_.cos(), as_.sin(), [&g1, &g2m, &e3], c);
    let make = |beta: f64, gamma: f64, mut x: [[f64; 3]; NP]| {
        let (x0, d01, d02) = hp(beta);
        let (xn, dn1, dn2) = hs(gamma);
        x[0] = x0;
        x[NP - 1] = xn;
        State {
            beta,
            gamma,
            x,
            ends: [d01, d02, dn1, dn2],
        }
    };
    // start: the affine image of the sphere's great circle
    let mut x0 = [[0.0; 3]; NP];
    for (i, xi) in x0.iter_mut().enumerate() {
        let ph = ap + (theta - as_ - ap) * i as f64 / PIECES;
        *xi = [0, 1, 2].map(|k| a[k] * (ph.cos() * e1[k] + ph.sin() * e2[k]));
    }
    let value = |st: &State| {
        let e: f64 = (0..NP - 1)
            .map(|i| arc_length(&st.x[i], &st.x[i + 1], &ia2).powi(2))
            .sum();
        let d0 = [0, 1, 2].map(|i| st.x[0][i] - p[i]);
        let dn = [0, 1, 2].map(|i| st.x[NP - 1][i] - s[i]);
        dot(&d0, &d0).sqrt() + dot(&dn, &dn).sqrt() + (PIECES * e).sqrt()
    };
    // the unknowns moved by t·step (inner points retracted radially onto the surface)
    let moved = |st: &State, d: &Derivs, step: &[[f64; 2]; NP], t: f64| {
        let mut x = st.x;
        for i in 1..NP - 1 {
            let y = [0, 1, 2].map(|k| {
                x[i][k] + t * (d.basis[i][0][k] * step[i][0] + d.basis[i][1][k] * step[i][1])
            });
            let n = (0..3).map(|k| y[k] * y[k] * ia2[k]).sum::<f64>().sqrt();
            x[i] = y.map(|v| v / n);
        }
        make(st.beta + t * step[0][0], st.gamma + t * step[NP - 1][0], x)
    };
    let mut st = make(0.0, 0.0, x0);
    let mut d = derivatives(&st, &p, &s, &ia2, true);
    let mut iterations = 0;
    while iterations < 50 {
        iterations += 1;
        let step = match newton_step(&d) {
            Some(x) => x,
            None => break,
        };
        let size = step
            .iter()
            .flat_map(|v| v.iter())
            .fold(0.0f64, |m, v| m.max(v.abs()));
        if size < FINAL_STEP {
            // converging quadratically: take this last step as it is
            st = moved(&st, &d, &step, 1.0);
            d = derivatives(&st, &p, &s, &ia2, false);
            break;
        }
        if size < TRUSTED_STEP {
            // inside the quadratic region: no line search
            st = moved(&st, &d, &step, 1.0);
            d = derivatives(&st, &p, &s, &ia2, true);
            continue;
        }
        let slope: f64 = (0..NP).map(|i| dot2(&d.grad[i], &step[i])).sum();
        let mut t = 1.0;
        let accepted = loop {
            let cand = moved(&st, &d, &step, t);
            if value(&cand) <= d.f + 1e-4 * t * slope {
                break Some(cand);
            }
            if t < 1e-3 {
                break None; // no decrease left: converged to rounding
            }
            t *= 0.5;
        };
        match accepted {
            Some(c) => {
                st = c;
                d = derivatives(&st, &p, &s, &ia2, true);
            }
            None => break,
        }
    }
    let (gx0, gxn, g, f) = (d.gx0, d.gxn, d.g, d.f);
    // the constraints' multipliers from the surface gradients at the tangent points
    let mult = |x: &[f64; 3], gx: &[f64; 3], pt: &[f64; 3]| {
        let n = [0, 1, 2].map(|k| ia2[k] * x[k]);
        let nn = dot(&n, &n).sqrt();
        let n = n.map(|v| v / nn);
        let proj = |v: [f64; 3]| {
            let c = dot(&v, &n);
            [0, 1, 2].map(|k| v[k] - c * n[k])
        };
        let cg = proj([0, 1, 2].map(|k| ia2[k] * pt[k]));
        let fg = proj(*gx);
        -dot(&fg, &cg) / dot(&cg, &cg)
    };
    let multipliers = [mult(&st.x[0], &gx0, &p), mult(&st.x[NP - 1], &gxn, &s)];
    Some(EllipsoidPath {
        points: st.x,
        surface_length: g,
        length: f,
        multipliers,
        iterations,
    })
}

fn dot2(a: &[f64; 2], b: &[f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// Gradient and Hessian of the path length in block form: block i belongs to point i (two
/// tangent coordinates for an inner point; β or γ and an unused slot for the ends).
struct Derivs {
    grad: [[f64; 2]; NP],
    /// Diagonal blocks and the blocks (i, i+1).
    diag: [[[f64; 2]; 2]; NP],
    off: [[[f64; 2]; 2]; NP],
    /// The Hessian is diag/off minus rho · v vᵀ.
    v: [[f64; 2]; NP],
    rho: f64,
    basis: [[[f64; 3]; 2]; NP],
    /// ∂f/∂x at the tangent points, and the surface length.
    gx0: [f64; 3],
    gxn: [f64; 3],
    g: f64,
    /// The total length.
    f: f64,
}

/// The gradient and, if `hessian`, the Hessian (zero otherwise) at a state.
fn derivatives(st: &State, p: &[f64; 3], s: &[f64; 3], ia2: &[f64; 3], hessian: bool) -> Derivs {
    let x = &st.x;
    // columns of each point's Jacobian: dx/dβ, dx/dγ at the ends, an orthonormal tangent
    // basis at the inner points
    let mut basis = [[[0.0; 3]; 2]; NP];
    basis[0][0] = st.ends[0];
    basis[NP - 1][0] = st.ends[2];
    for i in 1..NP - 1 {
        let n = [0, 1, 2].map(|k| ia2[k] * x[i][k]);
        let nn = dot(&n, &n).sqrt();
        let n = n.map(|v| v / nn);
        let k = if n[0].abs() < 0.6 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let t = [0, 1, 2].map(|j| k[j] - dot(&k, &n) * n[j]);
        let nt = dot(&t, &t).sqrt();
        let t = t.map(|v| v / nt);
        let b = [
            n[1] * t[2] - n[2] * t[1],
            n[2] * t[0] - n[0] * t[2],
            n[0] * t[1] - n[1] * t[0],
        ];
        basis[i] = [t, b];
    }
    let ncol = |i: usize| if i == 0 || i == NP - 1 { 1 } else { 2 };
    // Gram matrices of the columns (identity at the inner points)
    let gram = |i: usize| {
        let c = &basis[i];
        [
            [dot(&c[0], &c[0]), dot(&c[0], &c[1])],
            [dot(&c[1], &c[0]), dot(&c[1], &c[1])],
        ]
    };
    let pieces: [Piece; NP - 1] =
        std::array::from_fn(|i| arc_piece(&x[i], &x[i + 1], ia2, hessian));
    let e: f64 = pieces.iter().map(|pc| pc.g * pc.g).sum();
    let g = (PIECES * e).sqrt();
    let sc = PIECES / (2.0 * g);
    // ∂E/∂x and ∂f/∂x per point
    let mut de = [[0.0; 3]; NP];
    for (i, pc) in pieces.iter().enumerate() {
        for k in 0..3 {
            de[i][k] += 2.0 * pc.g * pc.ga[k];
            de[i + 1][k] += 2.0 * pc.g * pc.gb[k];
        }
    }
    let mut gx = de.map(|v| v.map(|c| sc * c));
    let d0 = [0, 1, 2].map(|k| x[0][k] - p[k]);
    let l0 = dot(&d0, &d0).sqrt();
    let u0 = d0.map(|v| v / l0);
    let dn = [0, 1, 2].map(|k| x[NP - 1][k] - s[k]);
    let ln = dot(&dn, &dn).sqrt();
    let un = dn.map(|v| v / ln);
    for k in 0..3 {
        gx[0][k] += u0[k];
        gx[NP - 1][k] += un[k];
    }
    let mut grad = [[0.0; 2]; NP];
    let mut v = [[0.0; 2]; NP];
    for i in 0..NP {
        for c in 0..ncol(i) {
            grad[i][c] = dot(&basis[i][c], &gx[i]);
            v[i][c] = dot(&basis[i][c], &de[i]);
        }
    }
    let mut diag = [[[0.0; 2]; 2]; NP];
    let mut off = [[[0.0; 2]; 2]; NP];
    let rho = PIECES * PIECES / (4.0 * g * g * g);
    let f = l0 + ln + g;
    if hessian {
        let proj = |i: usize, u: &[f64; 3]| {
            let c = &basis[i];
            [dot(&c[0], u), dot(&c[1], u)]
        };
        // the straight tangents: (I − u uᵀ)/l
        for (i, u, l) in [(0, &u0, l0), (NP - 1, &un, ln)] {
            let (gm, pu) = (gram(i), proj(i, u));
            diag[i][0][0] += (gm[0][0] - pu[0] * pu[0]) / l;
        }
        // the surface pieces: E = Σg² has the Hessian 2 Σ (∂g ∂gᵀ + g ∂²g), times sc
        for (i, pc) in pieces.iter().enumerate() {
            let j = i + 1;
            let w = 2.0 * sc;
            let (pgi, pgj) = (proj(i, &pc.ga), proj(j, &pc.gb));
            // the columns times ∂²g/∂w²
            let hc = |pt: usize, c: usize| {
                let col = &basis[pt][c];
                [0, 1, 2].map(|r| dot(&pc.hw[r], col))
            };
            let hi = [hc(i, 0), hc(i, 1)];
            let hj = [hc(j, 0), hc(j, 1)];
            for a in 0..ncol(i) {
                for b in 0..ncol(i) {
                    diag[i][a][b] += w * (pgi[a] * pgi[b] + pc.g * dot(&basis[i][a], &hi[b]));
                }
                for b in 0..ncol(j) {
                    off[i][a][b] += w * (pgi[a] * pgj[b] - pc.g * dot(&basis[i][a], &hj[b]));
                }
            }
            for a in 0..ncol(j) {
                for b in 0..ncol(j) {
                    diag[j][a][b] += w * (pgj[a] * pgj[b] + pc.g * dot(&basis[j][a], &hj[b]));
                }
            }
        }
        // curvature of the parametrisations
        diag[0][0][0] += dot(&gx[0], &st.ends[1]);
        diag[NP - 1][0][0] += dot(&gx[NP - 1], &st.ends[3]);
        for i in 1..NP - 1 {
            let k = -dot(&gx[i], &x[i]);
            let bb = &basis[i];
            for a in 0..2 {
                for b in 0..2 {
                    let q: f64 = (0..3).map(|c| bb[a][c] * ia2[c] * bb[b][c]).sum();
                    diag[i][a][b] += k * q;
                }
            }
        }
        // the ends' unused slots
        diag[0][1][1] = 1.0;
        diag[NP - 1][1][1] = 1.0;
    }
    Derivs {
        grad,
        diag,
        off,
        v,
        rho,
        basis,
        gx0: gx[0],
        gxn: gx[NP - 1],
        g,
        f,
    }
}

/// Solves (T + μI − ρ v vᵀ) δ = −grad for block tridiagonal T, raising μ until the matrix is
/// positive definite.
fn newton_step(d: &Derivs) -> Option<[[f64; 2]; NP]> {
    let scale = d
        .diag
        .iter()
        .map(|m| m[0][0].abs().max(m[1][1].abs()))
        .fold(0.0f64, f64::max);
    let mut mu = 0.0;
    for _ in 0..60 {
        if let Some(ch) = block_cholesky(&d.diag, &d.off, mu) {
            let y = block_solve(&ch, &d.grad);
            let w = block_solve(&ch, &d.v);
            let vy: f64 = (0..NP).map(|i| dot2(&d.v[i], &y[i])).sum();
            let vw: f64 = (0..NP).map(|i| dot2(&d.v[i], &w[i])).sum();
            let den = 1.0 - d.rho * vw;
            if den > 1e-10 {
                let c = d.rho * vy / den;
                let mut step = [[0.0; 2]; NP];
                for i in 0..NP {
                    for k in 0..2 {
                        step[i][k] = -(y[i][k] + c * w[i][k]);
                    }
                }
                return Some(step);
            }
        }
        mu = if mu == 0.0 { 1e-10 * scale } else { mu * 10.0 };
    }
    None
}

/// Lower block Cholesky factors (the diagonal blocks L_ii and the blocks L_{i+1,i}).
struct BlockChol {
    l: [[[f64; 2]; 2]; NP],
    sub: [[[f64; 2]; 2]; NP],
}

fn block_cholesky(
    diag: &[[[f64; 2]; 2]; NP],
    off: &[[[f64; 2]; 2]; NP],
    mu: f64,
) -> Option<BlockChol> {
    let mut l = [[[0.0; 2]; 2]; NP];
    let mut sub = [[[0.0; 2]; 2]; NP];
    for i in 0..NP {
        let mut m = diag[i];
        m[0][0] += mu;
        m[1][1] += mu;
        if i > 0 {
            // m −= S Sᵀ with S = L_{i,i−1}
            let s = &sub[i - 1];
            for a in 0..2 {
                for b in 0..2 {
                    m[a][b] -= s[a][0] * s[b][0] + s[a][1] * s[b][1];
                }
            }
        }
        if m[0][0] <= 0.0 {
            return None;
        }
        let l00 = m[0][0].sqrt();
        let l10 = m[1][0] / l00;
        let r = m[1][1] - l10 * l10;
        if r <= 0.0 {
            return None;
        }
        l[i] = [[l00, 0.0], [l10, r.sqrt()]];
        if i + 1 < NP {
            // L_{i+1,i} = H_{i+1,i} L_iiᵀ⁻¹, H_{i+1,i} = off[i]ᵀ
            let li = &l[i];
            for a in 0..2 {
                let h0 = off[i][0][a];
                let h1 = off[i][1][a];
                let s0 = h0 / li[0][0];
                let s1 = (h1 - s0 * li[1][0]) / li[1][1];
                sub[i][a] = [s0, s1];
            }
        }
    }
    Some(BlockChol { l, sub })
}

fn block_solve(ch: &BlockChol, b: &[[f64; 2]; NP]) -> [[f64; 2]; NP] {
    // forward: L z = b
    let mut z = [[0.0; 2]; NP];
    for i in 0..NP {
        let mut r = b[i];
        if i > 0 {
            let s = &ch.sub[i - 1];
            for a in 0..2 {
                r[a] -= s[a][0] * z[i - 1][0] + s[a][1] * z[i - 1][1];
            }
        }
        let l = &ch.l[i];
        z[i][0] = r[0] / l[0][0];
        z[i][1] = (r[1] - l[1][0] * z[i][0]) / l[1][1];
    }
    // backward: Lᵀ x = z
    let mut x = [[0.0; 2]; NP];
    for i in (0..NP).rev() {
        let mut r = z[i];
        if i + 1 < NP {
            let s = &ch.sub[i];
            for a in 0..2 {
                r[a] -= s[0][a] * x[i + 1][0] + s[1][a] * x[i + 1][1];
            }
        }
        let l = &ch.l[i];
        x[i][1] = r[1] / l[1][1];
        x[i][0] = (r[0] - l[1][0] * x[i][1]) / l[0][0];
    }
    x
}

/// Length of the path P → S over an ellipsoid with radii `radii` at the origin (axes along
/// x, y, z), and what the ellipsoid did ([`ellipsoid_wrap`]).
pub fn ellipsoid<D: DualNum<Primitive = f64> + Copy>(
    p: [D; 3],
    s: [D; 3],
    radii: [f64; 3],
    q: Quadrant,
) -> (D, WrapAction) {
    length_of(&p, &s, ellipsoid_wrap(p, s, radii, q))
}

/// The shortest path P → S over an ellipsoid with radii `radii` at the origin (axes along
/// x, y, z): what the ellipsoid did and, when it wraps, the tangent points and the surface
/// length ([`ellipsoid_path`]). The first derivatives of the length with respect to P and S
/// are exact (envelope theorem, see the module documentation: the tangency constraints'
/// terms ride on `surface`); second derivatives are approximate.
pub fn ellipsoid_wrap<D: DualNum<Primitive = f64> + Copy>(
    p: [D; 3],
    s: [D; 3],
    radii: [f64; 3],
    q: Quadrant,
) -> (WrapAction, Option<Tangents<D>>) {
    let (pr, sr) = (re3(&p), re3(&s));
    let f = |v: &[f64; 3]| (0..3).map(|i| (v[i] / radii[i]).powi(2)).sum::<f64>() - 1.0;
    if f(&pr) <= 0.0 || f(&sr) <= 0.0 {
        return (WrapAction::Inside, None);
    }
    let path = match ellipsoid_path(pr, sr, radii) {
        Some(x) => x,
        None => return (WrapAction::NoWrap, None),
    };
    let mid = path.points[NP / 2];
    if !q.active(&mid) {
        return (WrapAction::NoWrap, None);
    }
    let (x1, xn) = (path.points[0], path.points[NP - 1]);
    // λ (ptᵀ A x − 1), whose value is zero on the solution
    let constraint = |pt: &[D; 3], x: &[f64; 3], lam: f64| {
        (0..3).fold(D::zero(), |acc, k| {
            acc + (pt[k] - pt[k].re()) * (x[k] / (radii[k] * radii[k]))
        }) * lam
    };
    let surface = D::from(path.surface_length)
        + constraint(&p, &x1, path.multipliers[0])
        + constraint(&s, &xn, path.multipliers[1]);
    (
        WrapAction::Mandatory,
        Some(Tangents {
            r1: x1.map(D::from),
            r2: xn.map(D::from),
            surface,
        }),
    )
}
