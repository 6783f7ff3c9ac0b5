//! Muscle wrapping over spheres, cylinders and ellipsoids with OpenSim's semantics: the
//! length of a path segment P → S around the object and what the object did to it, generic
//! over dual numbers.
//!
//! Points are given in the wrap object's frame (centre at the origin; a cylinder's axis is +z,
//! an ellipsoid's radii are along x, y and z). The semantics follow OpenSim's `wrapLine` of
//! `OpenSim/Simulation/Wrap/WrapSphere.cpp`, `WrapCylinder.cpp` (the classic algorithm, before
//! the screw-wrap rewrite) and `WrapEllipsoid.cpp`; the lengths are the exact shortest paths
//! in closed form (sphere, cylinder) or from a small Newton solve (ellipsoid) instead of
//! OpenSim's iterated or planar approximations of them.
//!
//! # When a segment wraps ([`WrapAction`])
//!
//! * An end point inside the object (radial distance below the radius, ellipsoid function
//!   below 0): no wrap, the segment stays straight ([`WrapAction::Inside`]).
//! * Without a quadrant (`all`), and for every sphere and ellipsoid: the segment wraps when
//!   the straight segment crosses the object ([`WrapAction::Mandatory`]), the short way round
//!   unless a quadrant says otherwise (below).
//! * A cylinder with a quadrant (`-x`, `y`, ...; "active" is the side where that coordinate
//!   has the quadrant's sign, 0 counting as +):
//!   * P or S active: mandatory when the segment crosses the cylinder; when it misses, forced
//!     ([`WrapAction::Forced`]) if P and S are on different sides and the line's closest
//!     point to the axis is on the inactive side, else straight;
//!   * both inactive: always forced, crossing or not.
//!
//!   The direction round the axis comes from OpenSim's four tangent-point candidates (each
//!   point's counter-clockwise and clockwise one): if exactly one of P's is active the path
//!   leaves from it; otherwise, if S's clockwise-path arrival point is active the path goes
//!   clockwise, else (P's both active, or S's other point active) counter-clockwise, and with
//!   none of the four active the direction whose tangent points are further apart. The arc
//!   runs from P's tangent point to S's in that direction, [0, 2π): when that direction's
//!   tangents cross (the line passes that side without touching) it winds one turn further,
//!   as OpenSim's "long wrap" does.
//! * A finite cylinder: no wrap when both tangent points lie beyond its ends (|z| > length/2).
//!   We take the tangent points' heights on the exact helix; OpenSim tests its first estimate
//!   of them, so the cut-off can sit slightly elsewhere.
//! * A sphere with a quadrant: only a segment that crosses the sphere wraps (OpenSim tests the
//!   crossing before the quadrant), so nothing is forced. With both ends active it wraps the
//!   short way; otherwise it goes the far way round the great circle of P, S and the centre
//!   when the far side's tangent directions (r₁ − P) + (r₂ − S) point to the active side, as
//!   OpenSim's test does. OpenSim then stores that arc with a negative sign
//!   (`angle = -(2π - angle)`, a bug); we return the geometric length.
//! * An ellipsoid with a quadrant: a wrap whose middle lies on the inactive side is not
//!   applied (OpenSim flips its wrapping plane onto the active side instead; not modelled,
//!   DAS3 has no such ellipsoid). The wrap method (`hybrid`, `midpoint`, `axial`) only chooses
//!   OpenSim's wrapping plane and has no counterpart in the shortest path.
//! * A path of several segments: OpenSim wraps one segment per wrap object, the first that
//!   wraps mandatorily, else the forced one that lengthens its segment least (applied by
//!   `Shoulder::segment_length`).
//!
//! # Smoothness
//!
//! The wrapped length is the shortest path: a tangent from P, a geodesic on the surface (a
//! great circle, a helix, a geodesic of the ellipsoid) and a tangent to S. Where a mandatory
//! wrap starts (the straight segment first touches the object) the wrapped length equals |P−S|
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
    /// Parses `all`, `x`, `-x`, `+y`, ...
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
            "x" => 0,
            "y" => 1,
            "z" => 2,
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

/// Tangent–arc–tangent over a circle through the centre of the plane of P, S and the centre:
/// (tangent lengths, angle θ ∈ [0, π] between P and S, the tangent angles acos(R/|P|) +
/// acos(R/|S|)). The short arc is θ − the tangent angles; it is ≤ 0 when the line misses.
fn planar<D: DualNum<Primitive = f64> + Copy>(p: &[D], s: &[D], r: f64) -> (D, D, D) {
    let (np, ns) = (norm(p), norm(s));
    let dot = p.iter().zip(s).fold(D::zero(), |a, (x, y)| a + *x * *y);
    let cos = (dot / (np * ns)).re().clamp(-1.0, 1.0);
    // θ from atan2 of |p × s| and p·s (accurate near 0 and π)
    let cross2 = (np * ns) * (np * ns) - dot * dot;
    let sin = if cross2.re() > 0.0 {
        cross2.sqrt()
    } else {
        D::zero()
    };
    let theta = if cos.abs() < 1.0 {
        sin.atan2(dot)
    } else {
        D::from(cos.acos())
    };
    let alphas = (D::from(r) / np).acos() + (D::from(r) / ns).acos();
    let t = (np * np - r * r).sqrt() + (ns * ns - r * r).sqrt();
    (t, theta, alphas)
}

/// Length of the path P → S over a sphere of radius `r` at the origin, and what the sphere did.
pub fn sphere<D: DualNum<Primitive = f64> + Copy>(
    p: [D; 3],
    s: [D; 3],
    r: f64,
    q: Quadrant,
) -> (D, WrapAction) {
    let straight = || distance(&p, &s);
    let (pr, sr) = (re3(&p), re3(&s));
    if dot(&pr, &pr).sqrt() < r || dot(&sr, &sr).sqrt() < r {
        return (straight(), WrapAction::Inside);
    }
    let (t, theta, alphas) = planar(&p, &s, r);
    let phi = theta - alphas;
    if phi.re() <= 0.0 {
        return (straight(), WrapAction::NoWrap); // the segment misses: OpenSim tests this first
    }
    let short = t + phi * r;
    if q.active(&pr) && q.active(&sr) {
        return (short, WrapAction::Mandatory);
    }
    // OpenSim's constrained choice: the far side's tangent points (in the plane of P, S and
    // the centre, away from the other point), kept if their tangent directions
    // (r1 − P) + (r2 − S) point to the active side
    let (np, ns) = (dot(&pr, &pr).sqrt(), dot(&sr, &sr).sqrt());
    let e1 = pr.map(|x| x / np);
    let w = [0, 1, 2].map(|i| sr[i] - dot(&sr, &e1) * e1[i]);
    let nw = dot(&w, &w).sqrt();
    if nw < 1e-12 * ns {
        return (short, WrapAction::Mandatory); // P, centre, S in line: no plane to choose in
    }
    let e2 = w.map(|x| x / nw);
    let (th, a1, a2) = (theta.re(), (r / np).acos(), (r / ns).acos());
    let at = |ang: f64| [0, 1, 2].map(|i| r * (ang.cos() * e1[i] + ang.sin() * e2[i]));
    let (r1, r2) = (at(-a1), at(th + a2));
    let sum = [0, 1, 2].map(|i| (r1[i] - pr[i]) + (r2[i] - sr[i]));
    let far = match q {
        Quadrant::All => false,
        Quadrant::Side { axis, sign } => sum[axis] * sign >= 0.0,
    };
    if far {
        // the other way round the same great circle: 2π − θ − the tangent angles
        (
            short + (D::from(2.0 * PI) - theta * 2.0) * r,
            WrapAction::Mandatory,
        )
    } else {
        (short, WrapAction::Mandatory)
    }
}

/// Length of the path P → S over a cylinder of radius `r` and length `length` (centred, axis
/// z; `f64::INFINITY` for an infinite one), and what the cylinder did. The wrapped path is a
/// helix unrolled: √(L_planar² + Δz²).
pub fn cylinder<D: DualNum<Primitive = f64> + Copy>(
    p: [D; 3],
    s: [D; 3],
    r: f64,
    length: f64,
    q: Quadrant,
) -> (D, WrapAction) {
    let straight = || distance(&p, &s);
    let (pr, sr) = (re3(&p), re3(&s));
    let (dp, ds) = (pr[0].hypot(pr[1]), sr[0].hypot(sr[1]));
    if dp < r || ds < r {
        return (straight(), WrapAction::Inside);
    }
    // the muscle line's closest point to the axis
    let d = [sr[0] - pr[0], sr[1] - pr[1]];
    let dd = d[0] * d[0] + d[1] * d[1];
    if dd == 0.0 {
        return (straight(), WrapAction::NoWrap); // parallel to the axis
    }
    let t = -(pr[0] * d[0] + pr[1] * d[1]) / dd;
    let near = [
        pr[0] + t * d[0],
        pr[1] + t * d[1],
        pr[2] + t * (sr[2] - pr[2]),
    ];
    let crosses = near[0] * near[0] + near[1] * near[1] < r * r && t > 0.0 && t < 1.0;
    let (a1, a2) = (pr[1].atan2(pr[0]), sr[1].atan2(sr[0]));
    let (al1, al2) = ((r / dp).acos(), (r / ds).acos());
    // direction round the axis: +1 counter-clockwise (tangent points at a1 + al1, a2 − al2)
    let (dir, action) = match q {
        Quadrant::All => {
            if !crosses {
                return (straight(), WrapAction::NoWrap);
            }
            let ccw = (a2 - a1).rem_euclid(2.0 * PI) <= PI;
            (if ccw { 1.0 } else { -1.0 }, WrapAction::Mandatory)
        }
        Quadrant::Side { .. } => {
            let action = if q.active(&pr) || q.active(&sr) {
                if crosses {
                    WrapAction::Mandatory
                } else if q.active(&pr) != q.active(&sr) && !q.active(&near) {
                    WrapAction::Forced
                } else {
                    return (straight(), WrapAction::NoWrap);
                }
            } else {
                WrapAction::Forced // both on the inactive side
            };
            // OpenSim's candidate tangent points: a counter-clockwise, b clockwise of the point
            let tp = |ang: f64, z: f64| [r * ang.cos(), r * ang.sin(), z];
            let (r1a, r1b) = (tp(a1 + al1, pr[2]), tp(a1 - al1, pr[2]));
            let (r2a, r2b) = (tp(a2 + al2, sr[2]), tp(a2 - al2, sr[2]));
            let angle = |u: &[f64; 3], v: &[f64; 3]| {
                ((u[0] * v[0] + u[1] * v[1]) / (r * r))
                    .clamp(-1.0, 1.0)
                    .acos()
            };
            let ccw = match (q.active(&r1a), q.active(&r1b)) {
                (true, true) => !q.active(&r2a),
                (true, false) => true,
                (false, true) => false,
                (false, false) => {
                    if q.active(&r2a) {
                        false
                    } else if q.active(&r2b) {
                        true
                    } else {
                        angle(&r1a, &r2b) > angle(&r1b, &r2a)
                    }
                }
            };
            (if ccw { 1.0 } else { -1.0 }, action)
        }
    };
    // the arc from P's tangent point to S's in that direction, in [0, 2π)
    let raw = dir * (a2 - a1) - al1 - al2;
    let arc_re = raw.rem_euclid(2.0 * PI);
    if action == WrapAction::Mandatory && raw <= 0.0 && raw > -1e-9 {
        return (straight(), WrapAction::NoWrap); // touching: rounding at first contact
    }
    let turns = ((arc_re - raw) / (2.0 * PI)).round() * 2.0 * PI;
    let ang = |v: &[D; 3]| v[1].atan2(v[0]);
    let (np, ns) = (norm(&p[..2]), norm(&s[..2]));
    let arc =
        (ang(&s) - ang(&p)) * dir - (D::from(r) / np).acos() - (D::from(r) / ns).acos() + turns;
    let (tp, ts) = ((np * np - r * r).sqrt(), (ns * ns - r * r).sqrt());
    let l2 = tp + ts + arc * r;
    let dz = s[2] - p[2];
    // heights of the tangent points on the unrolled helix
    let (l2r, dzr) = (l2.re(), dz.re());
    let z1 = pr[2] + dzr * tp.re() / l2r;
    let z2 = pr[2] + dzr * (tp.re() + r * arc_re) / l2r;
    let h = 0.5 * length;
    if z1.abs() > h && z2.abs() > h {
        return (straight(), WrapAction::NoWrap);
    }
    ((l2 * l2 + dz * dz).sqrt(), action)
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
/// x, y, z), and what the ellipsoid did. First derivatives with respect to P and S are exact
/// (envelope theorem, see the module documentation); second derivatives are approximate.
pub fn ellipsoid<D: DualNum<Primitive = f64> + Copy>(
    p: [D; 3],
    s: [D; 3],
    radii: [f64; 3],
    q: Quadrant,
) -> (D, WrapAction) {
    let straight = || distance(&p, &s);
    let (pr, sr) = (re3(&p), re3(&s));
    let f = |v: &[f64; 3]| (0..3).map(|i| (v[i] / radii[i]).powi(2)).sum::<f64>() - 1.0;
    if f(&pr) <= 0.0 || f(&sr) <= 0.0 {
        return (straight(), WrapAction::Inside);
    }
    let path = match ellipsoid_path(pr, sr, radii) {
        Some(x) => x,
        None => return (straight(), WrapAction::NoWrap),
    };
    let mid = path.points[NP / 2];
    if !q.active(&mid) {
        return (straight(), WrapAction::NoWrap);
    }
    let (x1, xn) = (path.points[0], path.points[NP - 1]);
    let tangent = |pt: &[D; 3], x: &[f64; 3], lam: f64| {
        let d = norm(&[pt[0] - x[0], pt[1] - x[1], pt[2] - x[2]]);
        // λ (ptᵀ A x − 1), whose value is zero on the solution
        let c = (0..3).fold(D::zero(), |acc, k| {
            acc + (pt[k] - pt[k].re()) * (x[k] / (radii[k] * radii[k]))
        });
        d + c * lam
    };
    (
        tangent(&p, &x1, path.multipliers[0])
            + tangent(&s, &xn, path.multipliers[1])
            + path.surface_length,
        WrapAction::Mandatory,
    )
}
