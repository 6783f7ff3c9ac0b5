//! Muscle wrapping over spheres and cylinders: the shortest path from P to S around the
//! object, in closed form, generic over dual numbers.
//!
//! Points are given in the wrap object's frame (centre at the origin; a cylinder's axis is +z).
//! When the straight segment P–S misses the object the path is that segment; otherwise it is a
//! tangent from P, an arc (a great circle of the sphere, a helix on the cylinder) and a tangent
//! to S. With the arc angle φ = θ − acos(R/|P|) − acos(R/|S|) (θ the angle between P and S, for
//! the cylinder in the plane normal to the axis), the segment misses the object exactly when
//! φ ≤ 0, and the wrapped length `√(|P|² − R²) + √(|S|² − R²) + Rφ` (unrolled with the axial
//! rise for the cylinder) equals |P − S| there with the same first derivative: the length is
//! C¹ where a path starts or stops touching, smooth enough for a gradient-based optimiser.
//!
//! Quadrants (OpenSim's `quadrant`, e.g. `-x`): a wrap whose arc would lie on the other side
//! is not applied (the path stays straight). OpenSim additionally forces a path that passes
//! the forbidden side without touching around the allowed side; that case is not modelled yet.

use num_dual::DualNum;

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
}

fn norm<D: DualNum<Primitive = f64> + Copy>(v: &[D]) -> D {
    v.iter().fold(D::zero(), |s, x| s + *x * *x).sqrt()
}

/// Tangent–arc–tangent length in a plane through the centre: (wrapped length, arc angle φ).
/// φ ≤ 0 means the straight line misses the circle.
fn planar<D: DualNum<Primitive = f64> + Copy>(p: &[D], s: &[D], r: f64) -> (D, D) {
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
    let ap = (D::from(r) / np).acos();
    let as_ = (D::from(r) / ns).acos();
    let phi = theta - ap - as_;
    let t = (np * np - r * r).sqrt() + (ns * ns - r * r).sqrt();
    (t + phi * r, phi)
}

/// Length of the path P → S over a sphere of radius `r` at the origin, and whether it wraps.
pub fn sphere<D: DualNum<Primitive = f64> + Copy>(
    p: [D; 3],
    s: [D; 3],
    r: f64,
    q: Quadrant,
) -> (D, bool) {
    let straight = norm(&[s[0] - p[0], s[1] - p[1], s[2] - p[2]]);
    if norm(&p).re() <= r || norm(&s).re() <= r {
        return (straight, false); // a point inside: OpenSim does not wrap either
    }
    let (l, phi) = planar(&p, &s, r);
    if phi.re() <= 0.0 || !side_ok(&p, &s, q) {
        return (straight, false);
    }
    (l, true)
}

/// Length of the path P → S over an infinite cylinder of radius `r` about the z axis, and
/// whether it wraps (a helix unrolled: √(L_planar² + Δz²)).
pub fn cylinder<D: DualNum<Primitive = f64> + Copy>(
    p: [D; 3],
    s: [D; 3],
    r: f64,
    q: Quadrant,
) -> (D, bool) {
    let straight = norm(&[s[0] - p[0], s[1] - p[1], s[2] - p[2]]);
    let (p2, s2) = ([p[0], p[1]], [s[0], s[1]]);
    if norm(&p2).re() <= r || norm(&s2).re() <= r {
        return (straight, false);
    }
    let (l2, phi) = planar(&p2, &s2, r);
    if phi.re() <= 0.0 || !side_ok(&[p[0], p[1], D::zero()], &[s[0], s[1], D::zero()], q) {
        return (straight, false);
    }
    let dz = s[2] - p[2];
    ((l2 * l2 + dz * dz).sqrt(), true)
}

/// Whether the wrap lies on the allowed side: the short arc is on the side of the chord's
/// midpoint (P + S)/2, so its sign along the quadrant's axis decides.
fn side_ok<D: DualNum<Primitive = f64> + Copy>(p: &[D], s: &[D], q: Quadrant) -> bool {
    match q {
        Quadrant::All => true,
        Quadrant::Side { axis, sign } => {
            let m = (p[axis] + s[axis]).re() * 0.5;
            m * sign >= 0.0
        }
    }
}
