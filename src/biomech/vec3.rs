//! 3-vectors and 3×3 matrices of scalars (plain arrays, generic over dual numbers) for the
//! multibody tree, the muscle paths and the wrap objects.
//!
//! Plain arrays rather than nalgebra: on dual numbers the fixed-size loops here compile to
//! the same code, and the `_f` products with `f64` model constants skip the constant zeros
//! (a planar model's z components, the zero products of inertia), which nalgebra cannot know.

use num_dual::DualNum;

/// A 3-vector.
pub type V3<D> = [D; 3];
/// A 3×3 matrix, row-major.
pub type M3<D> = [[D; 3]; 3];

/// A constant vector as `D`.
pub fn c<D: DualNum<Primitive = f64> + Copy>(v: [f64; 3]) -> V3<D> {
    [D::from(v[0]), D::from(v[1]), D::from(v[2])]
}

/// a + b.
pub fn add<D: DualNum<Primitive = f64> + Copy>(a: V3<D>, b: V3<D>) -> V3<D> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
/// a − b.
pub fn sub<D: DualNum<Primitive = f64> + Copy>(a: V3<D>, b: V3<D>) -> V3<D> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
/// s a.
pub fn scale<D: DualNum<Primitive = f64> + Copy>(a: V3<D>, s: D) -> V3<D> {
    [a[0] * s, a[1] * s, a[2] * s]
}
/// a · b.
pub fn dot<D: DualNum<Primitive = f64> + Copy>(a: V3<D>, b: V3<D>) -> D {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
/// a × b.
pub fn cross<D: DualNum<Primitive = f64> + Copy>(a: V3<D>, b: V3<D>) -> V3<D> {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
/// |a|.
pub fn norm<D: DualNum<Primitive = f64> + Copy>(a: V3<D>) -> D {
    dot(a, a).sqrt()
}
/// M v.
pub fn mul<D: DualNum<Primitive = f64> + Copy>(m: &M3<D>, v: V3<D>) -> V3<D> {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}
/// A B.
pub fn matmul<D: DualNum<Primitive = f64> + Copy>(a: &M3<D>, b: &M3<D>) -> M3<D> {
    let mut r = [[D::zero(); 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    r
}
/// Mᵀ v.
pub fn mul_t<D: DualNum<Primitive = f64> + Copy>(m: &M3<D>, v: V3<D>) -> V3<D> {
    [
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    ]
}

/// M v for a constant `v`, skipping its zero components.
pub fn mul_f<D: DualNum<Primitive = f64> + Copy>(m: &M3<D>, v: [f64; 3]) -> V3<D> {
    let mut r = [D::zero(); 3];
    let mut first = true;
    for k in 0..3 {
        if v[k] != 0.0 {
            for i in 0..3 {
                r[i] = if first {
                    m[i][k] * v[k]
                } else {
                    r[i] + m[i][k] * v[k]
                };
            }
            first = false;
        }
    }
    r
}

/// Column `k` of `m`.
pub fn column<D: Copy>(m: &M3<D>, k: usize) -> V3<D> {
    [m[0][k], m[1][k], m[2][k]]
}

/// a × b for a constant `b`, skipping its zero components.
pub fn cross_f<D: DualNum<Primitive = f64> + Copy>(a: V3<D>, b: [f64; 3]) -> V3<D> {
    let term = |x: D, y: f64, z: D, w: f64| match (y != 0.0, w != 0.0) {
        (true, true) => x * y - z * w,
        (true, false) => x * y,
        (false, true) => -(z * w),
        (false, false) => D::zero(),
    };
    [
        term(a[1], b[2], a[2], b[1]),
        term(a[2], b[0], a[0], b[2]),
        term(a[0], b[1], a[1], b[0]),
    ]
}

/// The principal axis `k` and the sign of a unit axis that is ±e_k exactly, else None.
pub fn principal_axis(axis: [f64; 3]) -> Option<(usize, f64)> {
    let k = axis.iter().position(|a| a.abs() == 1.0)?;
    let others_zero = (0..3).all(|i| i == k || axis[i] == 0.0);
    others_zero.then_some((k, axis[k]))
}

/// Rotation by angle `q` about the unit axis `k` (Rodrigues).
pub fn axis_angle<D: DualNum<Primitive = f64> + Copy>(k: [f64; 3], q: D) -> M3<D> {
    let (s, co) = q.sin_cos();
    let v = D::one() - co;
    let [x, y, z] = k;
    [
        [co + v * (x * x), v * (x * y) - s * z, v * (x * z) + s * y],
        [v * (x * y) + s * z, co + v * (y * y), v * (y * z) - s * x],
        [v * (x * z) - s * y, v * (y * z) + s * x, co + v * (z * z)],
    ]
}

/// `r · R(axis, q)`: `r` rotated by angle `q` about the unit `axis` of its own frame (`r` =
/// None: the identity). An axis ±e_k mixes two columns of `r` by one sine and cosine (the
/// RX/RY/RZ joint models of Pinocchio); any other axis goes through Rodrigues' matrix.
pub fn rotate<D: DualNum<Primitive = f64> + Copy>(
    r: Option<&M3<D>>,
    axis: [f64; 3],
    q: D,
) -> M3<D> {
    let Some((k, sign)) = principal_axis(axis) else {
        let a = axis_angle(axis, q);
        return match r {
            Some(r) => matmul(r, &a),
            None => a,
        };
    };
    let (s, co) = q.sin_cos();
    let s = if sign < 0.0 { -s } else { s };
    // R e_i = co e_i + s e_j, R e_j = −s e_i + co e_j, R e_k = e_k
    let (i, j) = ((k + 1) % 3, (k + 2) % 3);
    match r {
        None => {
            let mut m = [[D::zero(); 3]; 3];
            m[k][k] = D::one();
            m[i][i] = co;
            m[j][i] = s;
            m[i][j] = -s;
            m[j][j] = co;
            m
        }
        Some(r) => {
            let mut m = *r;
            for row in 0..3 {
                let (a, b) = (r[row][i], r[row][j]);
                m[row][i] = a * co + b * s;
                m[row][j] = b * co - a * s;
            }
            m
        }
    }
}

/// The identity.
pub fn identity<D: DualNum<Primitive = f64> + Copy>() -> M3<D> {
    let (o, z) = (D::one(), D::zero());
    [[o, z, z], [z, o, z], [z, z, o]]
}
