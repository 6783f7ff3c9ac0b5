//! OpenSim's ellipsoid wrap (`WrapEllipsoid::wrapLine`, OpenSim 4.6): the path lies in a
//! wrapping plane through P, S and a surface point c1 chosen by the PathWrap's method, and
//! runs along the ellipse where that plane cuts the ellipsoid.
//!
//! * `midpoint`: c1 is the surface point closest to the middle of the chord where the
//!   straight segment crosses the ellipsoid.
//! * `axial` ("Frans"): c1 is the surface point closest to where the chord crosses the
//!   coordinate plane of the axis most parallel to it (a 2-D point-to-ellipse problem).
//! * `hybrid` (the default): the axial c1 when the chord is nearly parallel to an axis
//!   (|cos| > 0.9), the "fan" c1 (the mean direction from 298 chord points to their closest
//!   surface points, from the chord's middle) when it is not (|cos| < 0.7073), a blend
//!   between; the axial weight also fades out when the axial point nears the chord's ends.
//!
//! With a quadrant, a c1 on the inactive side is mirrored to the active side (and, by the
//! fan weight, pulled back towards the plane). The tangent points are where the lines from P
//! and S in the wrapping plane touch the ellipse; OpenSim finds them by a Levenberg–Marquardt
//! iteration stopped at a squared residual of 1e-8 (in coordinates scaled by
//! 3 / (a + b + c)), which leaves them up to a few tenths of a millimetre along the ellipse
//! from the exact points computed here; the length is stationary there (the difference in
//! length is below 1e-6 m). The surface length is OpenSim's: the polygon through points of
//! the ellipse at equal angles about the plane's point on its largest-component axis, one
//! piece per millimetre of chord (at most 499). With a quadrant, a path whose first or last
//! piece turns back towards P or S goes the far way round the ellipse instead.
//!
//! Generic over dual numbers: the closest-point Newton iterations run in the dual type, the
//! tangent points are in closed form, and the choices are made on the values.

use super::{Quadrant, Tangents, WrapAction};
use crate::biomech::vec3;
use num_dual::DualNum;
use std::f64::consts::PI;

/// How OpenSim chooses an ellipsoid's wrapping plane (the PathWrap `method`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlaneMethod {
    /// OpenSim's default: axial, fan or a blend (see the module documentation).
    Hybrid,
    /// The closest surface point to the chord's middle.
    Midpoint,
    /// The closest surface point to the chord's crossing of a coordinate plane.
    Axial,
}

impl PlaneMethod {
    /// Parses OpenSim's `hybrid`, `midpoint`, `axial`.
    pub fn parse(s: &str) -> Option<PlaneMethod> {
        match s.trim() {
            "hybrid" => Some(PlaneMethod::Hybrid),
            "midpoint" => Some(PlaneMethod::Midpoint),
            "axial" => Some(PlaneMethod::Axial),
            _ => None,
        }
    }
}

const MU_BLEND_MIN: f64 = 0.7073;
const MU_BLEND_MAX: f64 = 0.9;
const FAN_SAMPLES: usize = 300;
const SV_BOUNDARY_BLEND: f64 = 0.3;
/// OpenSim's `ROUNDOFF_ERROR` for "equal to zero".
const ROUNDOFF: f64 = 2e-13;

type V<D> = [D; 3];

fn unit<D: DualNum<Primitive = f64> + Copy>(v: V<D>) -> V<D> {
    let n = vec3::norm(v);
    if n.re() == 0.0 {
        v
    } else {
        v.map(|x| x / n)
    }
}

fn lerp<D: DualNum<Primitive = f64> + Copy>(a: &V<D>, b: &V<D>, t: D) -> V<D> {
    [0, 1, 2].map(|i| a[i] + (b[i] - a[i]) * t)
}

/// The point of the ellipse (x/a)² + (y/b)² = 1 closest to (u, v) (Eberly's Newton iteration
/// with OpenSim's special cases near the axes).
fn closest_on_ellipse<D: DualNum<Primitive = f64> + Copy>(a: f64, b: f64, u: D, v: D) -> (D, D) {
    let (a2, b2) = (a * a, b * b);
    let near_x = u.re().abs() <= ROUNDOFF;
    let near_y = v.re().abs() <= ROUNDOFF;
    if near_x && near_y {
        return if a < b {
            (D::from(if u.re() < 0.0 { -a } else { a }), v)
        } else {
            (u, D::from(if v.re() < 0.0 { -b } else { b }))
        };
    }
    if near_x {
        if a >= b || v.re().abs() >= b - a2 / b {
            return (u, D::from(if v.re() >= 0.0 { b } else { -b }));
        }
        let y = v * (b2 / (b2 - a2));
        let yb = y / b;
        return ((D::one() - yb * yb).abs().sqrt() * a, y);
    }
    if near_y {
        if b >= a || u.re().abs() >= a - b2 / a {
            return (D::from(if u.re() >= 0.0 { a } else { -a }), v);
        }
        let x = u * (a2 / (a2 - b2));
        let xa = x / a;
        return (x, (D::one() - xa * xa).abs().sqrt() * b);
    }
    let (a2u2, b2v2) = (u * u * a2, v * v * b2);
    let mut t = if (u.re() / a).powi(2) + (v.re() / b).powi(2) < 1.0 {
        D::zero()
    } else {
        (u * u + v * v).sqrt() * a.max(b)
    };
    let (mut p, mut q) = (t + a2, t + b2);
    for _ in 0..64 {
        p = t + a2;
        q = t + b2;
        let f = p * p * q * q - a2u2 * q * q - b2v2 * p * p;
        if f.re().abs() < 1e-9 {
            break;
        }
        let fp = (p * q * (p + q) - a2u2 * q - b2v2 * p) * 2.0;
        t -= f / fp;
    }
    (u * a2 / p, v * b2 / q)
}

/// The point of the ellipsoid with radii `a` closest to `x` (OpenSim's `findClosestPoint`):
/// near a coordinate plane (or on the one given by `axis`) the 2-D problem in that plane.
fn closest<D: DualNum<Primitive = f64> + Copy>(a: &[f64; 3], x: V<D>, axis: Option<usize>) -> V<D> {
    let axis = axis.or_else(|| {
        // the plane whose ellipse has the smallest radii sum
        (0..3)
            .filter(|&i| x[i].re().abs() <= ROUNDOFF)
            .min_by(|&i, &j| {
                let s = |k: usize| (0..3).filter(|&m| m != k).map(|m| a[m]).sum::<f64>();
                s(i).partial_cmp(&s(j)).unwrap()
            })
    });
    match axis {
        Some(0) => {
            let (y, z) = closest_on_ellipse(a[1], a[2], x[1], x[2]);
            [x[0], y, z]
        }
        Some(1) => {
            let (z, xx) = closest_on_ellipse(a[2], a[0], x[2], x[0]);
            [xx, x[1], z]
        }
        Some(_) => {
            let (xx, y) = closest_on_ellipse(a[0], a[1], x[0], x[1]);
            [xx, y, x[2]]
        }
        None => closest_general(a, x),
    }
}

fn closest_general<D: DualNum<Primitive = f64> + Copy>(a: &[f64; 3], x: V<D>) -> V<D> {
    let a2 = a.map(|r| r * r);
    let w = [0, 1, 2].map(|i| x[i] * x[i] * a2[i]);
    let outside = (0..3).map(|i| (x[i].re() / a[i]).powi(2)).sum::<f64>() >= 1.0;
    let mut t = if outside {
        vec3::norm(x) * a[0].max(a[1]).max(a[2])
    } else {
        D::zero()
    };
    for _ in 0..64 {
        let (p, q, r) = (t + a2[0], t + a2[1], t + a2[2]);
        let f = p * p * q * q * r * r
            - w[0] * q * q * r * r
            - w[1] * p * p * r * r
            - w[2] * p * p * q * q;
        if f.re().abs() < 1e-9 {
            break;
        }
        let fp = (p * q * r * (q * r + p * r + p * q)
            - w[0] * q * r * (q + r)
            - w[1] * p * r * (p + r)
            - w[2] * p * q * (p + q))
            * 2.0;
        t -= f / fp;
    }
    [0, 1, 2].map(|i| x[i] * a2[i] / (t + a2[i]))
}

/// OpenSim's c1 (the surface point the wrapping plane passes through) and the weight by
/// which a c1 mirrored to a quadrant's active side is pulled back (the fan weight, or where
/// there was no fan 1 − (μ − 0.7073) / (0.9 − 0.7073) with μ the chord's largest direction
/// cosine), from the chord r1 → r2 of the scaled ellipsoid `a`.
fn plane_point<D: DualNum<Primitive = f64> + Copy>(
    a: &[f64; 3],
    dir: &V<D>,
    r1: &V<D>,
    r2: &V<D>,
    method: PlaneMethod,
) -> (V<D>, D) {
    let r1r2 = vec3::sub(*r2, *r1);
    let mid = lerp(r1, r2, D::from(0.5));
    let mut mu = unit(*dir).map(|x| x.abs());
    let best = (1..3).fold(0, |b, i| if mu[i].re() > mu[b].re() { i } else { b });
    let no_fan = |m: D| D::one() - (m - MU_BLEND_MIN) / (MU_BLEND_MAX - MU_BLEND_MIN);
    if method == PlaneMethod::Midpoint {
        return (closest(a, mid, None), no_fan(mu[best]));
    }
    let t = -r1[best] / r1r2[best];
    let frans = closest(a, lerp(r1, r2, t), Some(best));
    if method == PlaneMethod::Axial {
        return (frans, no_fan(mu[best]));
    }
    if mu[best].re() > MU_BLEND_MIN {
        // fade the axial point out near the chord's ends
        let tr = t.re();
        let s = if !(0.0..=1.0).contains(&tr) {
            D::zero()
        } else if tr < SV_BOUNDARY_BLEND {
            t / SV_BOUNDARY_BLEND
        } else if tr > 1.0 - SV_BOUNDARY_BLEND {
            (D::one() - t) / SV_BOUNDARY_BLEND
        } else {
            D::one()
        };
        if s.re() < 1.0 {
            mu[best] = (mu[best] - MU_BLEND_MIN) * s + MU_BLEND_MIN;
        }
    }
    if mu[best].re() >= MU_BLEND_MAX {
        return (frans, no_fan(mu[best]));
    }
    // the fan: the mean direction from chord points to their closest surface points
    let mut sum = [D::zero(); 3];
    for i in 1..FAN_SAMPLES - 1 {
        let x = lerp(r1, r2, D::from(i as f64 / FAN_SAMPLES as f64));
        let v = unit(vec3::sub(closest(a, x, None), x));
        sum = vec3::add(sum, v);
    }
    let fan = vec3::add(mid, unit(sum));
    if mu[best].re() <= MU_BLEND_MIN {
        return (closest(a, fan, None), D::one());
    }
    let tt = (mu[best] - MU_BLEND_MIN) / (MU_BLEND_MAX - MU_BLEND_MIN);
    let fan_c1 = closest(a, fan, None);
    let blend = lerp(&fan_c1, &frans, tt);
    (closest(a, blend, None), D::one() - tt)
}

/// The tangent point from `p` in the plane n·x + n4 = 0 on the ellipsoid `a` nearest `start`:
/// where the plane, the polar plane of p (pᵀA x = 1) and the ellipsoid meet.
fn tangent_point<D: DualNum<Primitive = f64> + Copy>(
    a: &[f64; 3],
    p: &V<D>,
    n: &V<D>,
    n4: D,
    start: &[f64; 3],
) -> V<D> {
    let ia = a.map(|r| 1.0 / (r * r));
    let m = [0, 1, 2].map(|i| p[i] * ia[i]);
    let d = vec3::cross(*n, m);
    // a point of both planes: α n + β m
    let (nn, nm, mm) = (vec3::dot(*n, *n), vec3::dot(*n, m), vec3::dot(m, m));
    let det = nn * mm - nm * nm;
    let (al, be) = ((-n4 * mm - nm) / det, (nn + n4 * nm) / det);
    let r0 = [0, 1, 2].map(|i| n[i] * al + m[i] * be);
    let q = |u: &V<D>, v: &V<D>| (0..3).fold(D::zero(), |s, i| s + u[i] * v[i] * ia[i]);
    let (qa, qb, qc) = (q(&d, &d), q(&r0, &d) * 2.0, q(&r0, &r0) - 1.0);
    let disc = qb * qb - qa * qc * 4.0;
    let sq = if disc.re() > 0.0 {
        disc.sqrt()
    } else {
        D::zero()
    };
    let at = |sgn: f64| {
        let l = (-qb + sq * sgn) / (qa * 2.0);
        [0, 1, 2].map(|i| r0[i] + d[i] * l)
    };
    let (x1, x2) = (at(1.0), at(-1.0));
    let dist = |x: &V<D>| (0..3).map(|i| (x[i].re() - start[i]).powi(2)).sum::<f64>();
    if dist(&x1) <= dist(&x2) {
        x1
    } else {
        x2
    }
}

/// OpenSim's surface path: the polygon through points of the plane's ellipse from r1 to r2
/// (the far way round with `far`), one piece per millimetre of the unscaled chord.
fn surface_polygon<D: DualNum<Primitive = f64> + Copy>(
    a: &[f64; 3],
    r1: &V<D>,
    r2: &V<D>,
    n: &V<D>,
    n4: D,
    far: bool,
    factor: f64,
) -> Vec<V<D>> {
    let chord = vec3::norm(vec3::sub(*r1, *r2)).re() / factor;
    if chord < 0.001 {
        return vec![*r1, *r2];
    }
    let pieces = ((chord / 0.001) as usize).min(499);
    let k = (1..3).fold(0, |b, i| {
        if n[i].re().abs() > n[b].re().abs() {
            i
        } else {
            b
        }
    });
    let mut a0 = [D::zero(); 3];
    a0[k] = -n4 / n[k];
    let ar1 = unit(vec3::sub(*r1, a0));
    let ar2 = unit(vec3::sub(*r2, a0));
    let phi0 = vec3::dot(ar1, ar2).acos();
    let dphi = if far {
        -(D::from(2.0 * PI) - phi0) / pieces as f64
    } else {
        phi0 / pieces as f64
    };
    let z = unit(vec3::cross(ar1, ar2));
    let y = vec3::cross(z, ar1);
    let f2 = [0, 1, 2].map(|i| a0[i] / a[i]);
    let mut pts = vec![*r1];
    for i in 1..pieces {
        let phi = dphi * i as f64;
        let r = [0, 1, 2].map(|j| ar1[j] * phi.cos() + y[j] * phi.sin());
        let f1 = [0, 1, 2].map(|j| r[j] / a[j]);
        let (aa, bb, cc) = (
            vec3::dot(f1, f1),
            vec3::dot(f1, f2) * 2.0,
            vec3::dot(f2, f2) - 1.0,
        );
        let l = (-bb + (bb * bb - aa * cc * 4.0).sqrt()) / (aa * 2.0);
        pts.push([0, 1, 2].map(|j| a0[j] + r[j] * l));
    }
    pts.push(*r2);
    pts
}

/// The path P → S over an ellipsoid with radii `radii` at the origin (axes along x, y, z)
/// with OpenSim's wrapping plane and surface polygon (see the module documentation): what
/// the ellipsoid did and, when it wraps, the tangent points and the surface length. As in
/// OpenSim, a wrap is always mandatory.
pub fn ellipsoid_plane_wrap<D: DualNum<Primitive = f64> + Copy>(
    p: [D; 3],
    s: [D; 3],
    radii: [f64; 3],
    q: Quadrant,
    method: PlaneMethod,
) -> (WrapAction, Option<Tangents<D>>) {
    // OpenSim scales everything by 3 / (a + b + c)
    let factor = 3.0 / (radii[0] + radii[1] + radii[2]);
    let a = radii.map(|r| r * factor);
    let (p1, p2) = (p.map(|x| x * factor), s.map(|x| x * factor));
    let ell = |x: &V<D>| (0..3).map(|i| (x[i].re() / a[i]).powi(2)).sum::<f64>() - 1.0;
    let (p1e, p2e) = (ell(&p1), ell(&p2));
    if p1e < -1e-4 || p2e < -1e-4 {
        return (WrapAction::Inside, None);
    }
    let (u1, u2) = (unit(p1), unit(p2));
    if (vec3::dot(u1, u2).re() - 1.0).abs() < 1e-4 {
        return (WrapAction::NoWrap, None);
    }
    let p1p2 = vec3::sub(p1, p2);
    let f1 = [0, 1, 2].map(|i| p1p2[i] / a[i]);
    let f2 = [0, 1, 2].map(|i| p2[i] / a[i]);
    let (aa, bb, cc) = (
        vec3::dot(f1, f1),
        vec3::dot(f1, f2) * 2.0,
        vec3::dot(f2, f2) - 1.0,
    );
    let disc = bb * bb - aa * cc * 4.0;
    if disc.re() < 0.0 {
        return (WrapAction::NoWrap, None);
    }
    let (l1, l2) = (
        (-bb + disc.sqrt()) / (aa * 2.0),
        (-bb - disc.sqrt()) / (aa * 2.0),
    );
    if !(0.0 < l1.re() && l1.re() < 1.0 && 0.0 < l2.re() && l2.re() < 1.0) {
        return (WrapAction::NoWrap, None);
    }
    let r1 = [0, 1, 2].map(|i| p2[i] + p1p2[i] * l1);
    let r2 = [0, 1, 2].map(|i| p2[i] + p1p2[i] * l2);
    let (mut c1, fan) = plane_point(&a, &p1p2, &r1, &r2, method);
    if let Quadrant::Side { axis, sign } = q {
        if (if c1[axis].re() >= 0.0 { 1.0 } else { -1.0 }) != sign {
            // mirror c1 to the active side, pulled back towards the plane by the fan weight
            let orig = c1[axis];
            c1[axis] = -c1[axis];
            let w = if fan.re() > 1.0 { D::one() } else { fan };
            if w.re() > 0.0 {
                let bisection = (orig + c1[axis]) * 0.5;
                c1[axis] += (bisection - c1[axis]) * w;
                c1 = closest(&a, c1, None);
            }
        }
    }
    let n = unit(vec3::cross(p1p2, vec3::sub(p1, c1)));
    let n4 = -vec3::dot(n, c1);
    let c1r = c1.map(|x| x.re());
    let t1 = if p1e.abs() < 1e-4 {
        p1
    } else {
        tangent_point(&a, &p1, &n, n4, &c1r)
    };
    let t2 = if p2e.abs() < 1e-4 {
        p2
    } else {
        tangent_point(&a, &p2, &n, n4, &c1r)
    };
    let mut pts = surface_polygon(&a, &t1, &t2, &n, n4, false, factor);
    if q != Quadrant::All && pts.len() > 2 {
        // a first or last piece turning back towards P or S: the far way round
        let back = |x: &V<D>, t: &V<D>, w: &V<D>| {
            vec3::dot(unit(vec3::sub(*x, *t)), unit(vec3::sub(*w, *t))).re() > 0.0
        };
        if back(&p1, &t1, &pts[1]) || back(&p2, &t2, &pts[pts.len() - 2]) {
            pts = surface_polygon(&a, &t1, &t2, &n, n4, true, factor);
        }
    }
    let surface = pts
        .windows(2)
        .fold(D::zero(), |l, w| l + vec3::norm(vec3::sub(w[1], w[0])));
    (
        WrapAction::Mandatory,
        Some(Tangents {
            r1: t1.map(|x| x / factor),
            r2: t2.map(|x| x / factor),
            surface: surface / factor,
        }),
    )
}
