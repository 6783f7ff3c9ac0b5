//! 3-vectors and 3×3 matrices of any dual number: the few operations the spatial models need
//! (nalgebra's types would need its scalar traits on every generic bound).

use num_dual::DualNum;

/// A 3-vector.
pub type V3<D> = [D; 3];
/// A 3×3 matrix, row-major.
pub type M3<D> = [[D; 3]; 3];

/// A constant vector.
pub fn constant<D: DualNum<Primitive = f64> + Copy>(v: [f64; 3]) -> V3<D> {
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
/// M p for a constant p.
pub fn mul_const<D: DualNum<Primitive = f64> + Copy>(m: &M3<D>, p: [f64; 3]) -> V3<D> {
    [0, 1, 2].map(|i| m[i][0] * p[0] + m[i][1] * p[1] + m[i][2] * p[2])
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
/// C v for a constant matrix C.
pub fn const_mul<D: DualNum<Primitive = f64> + Copy>(c: &[[f64; 3]; 3], v: V3<D>) -> V3<D> {
    [0, 1, 2].map(|i| v[0] * c[i][0] + v[1] * c[i][1] + v[2] * c[i][2])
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

/// The identity.
pub fn identity<D: DualNum<Primitive = f64> + Copy>() -> M3<D> {
    let (o, z) = (D::one(), D::zero());
    [[o, z, z], [z, o, z], [z, z, o]]
}
