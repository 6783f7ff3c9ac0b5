//! Functions of one coordinate as OpenSim models them (`Constant`, `LinearFunction`,
//! `SimmSpline` = `NaturalCubicSpline`, `PiecewiseLinearFunction`, `PolynomialFunction`,
//! `MultiplierFunction`), and their composition (a coordinate coupler substituted into a
//! joint's function). Evaluated with their first and second derivatives on any dual number,
//! so that a joint whose angle is f(q) has the exact velocity f′(q) u and acceleration
//! f′(q) u̇ + f″(q) u².
//!
//! The spline is OpenSim's `SimmSpline`: an interpolating cubic whose end conditions match the
//! third derivatives of the cubics through the first and the last four points (Forsythe,
//! Malcolm and Moler), continued linearly with the end slopes outside its knots. Its
//! coefficients are computed as OpenSim computes them, so values agree to rounding.

use num_dual::DualNum;

/// A function of one variable.
#[derive(Debug, Clone, PartialEq)]
pub enum Function {
    /// f(x) = c.
    Constant(f64),
    /// f(x) = slope · x + intercept.
    Linear {
        /// Slope.
        slope: f64,
        /// Value at 0.
        intercept: f64,
    },
    /// A cubic spline through knots.
    Spline(Spline),
    /// Straight lines between knots, continued with the end slopes.
    PiecewiseLinear {
        /// Knots (increasing).
        x: Vec<f64>,
        /// Values at the knots.
        y: Vec<f64>,
    },
    /// Σ c_k x^(n−1−k): coefficients from the highest power to the constant.
    Polynomial(Vec<f64>),
    /// scale · f(x).
    Multiplier {
        /// Factor.
        scale: f64,
        /// f.
        inner: Box<Function>,
    },
    /// outer(inner(x)).
    Compose {
        /// Applied second.
        outer: Box<Function>,
        /// Applied first.
        inner: Box<Function>,
    },
}

/// A cubic spline: on [x_k, x_{k+1}], y_k + b_k t + c_k t² + d_k t³ with t = x − x_k.
#[derive(Debug, Clone, PartialEq)]
pub struct Spline {
    x: Vec<f64>,
    y: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
}

/// OpenSim's smallest knot spacing (`TINY_NUMBER` of `SimmMacros.h`).
const TINY: f64 = 1e-7;

impl Spline {
    /// OpenSim's `SimmSpline` through (x, y); `None` unless there are at least two knots of
    /// equal count.
    pub fn simm(x: Vec<f64>, y: Vec<f64>) -> Option<Spline> {
        let n = x.len();
        if n < 2 || y.len() != n {
            return None;
        }
        let (mut b, mut c, mut d) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        if n == 2 {
            let s = (y[1] - y[0]) / (x[1] - x[0]).max(TINY);
            b = vec![s, s];
            return Some(Spline { x, y, b, c, d });
        }
        let (nm1, nm2) = (n - 1, n - 2);
        // tridiagonal system: b diagonal, d off-diagonal, c right-hand side
        d[0] = (x[1] - x[0]).max(TINY);
        c[1] = (y[1] - y[0]) / d[0];
        for i in 1..nm1 {
            d[i] = (x[i + 1] - x[i]).max(TINY);
            b[i] = 2.0 * (d[i - 1] + d[i]);
            c[i + 1] = (y[i + 1] - y[i]) / d[i];
            c[i] = c[i + 1] - c[i];
        }
        // end conditions: third derivatives from divided differences
        b[0] = -d[0];
        b[nm1] = -d[nm2];
        c[0] = 0.0;
        c[nm1] = 0.0;
        if n > 3 {
            let d31 = (x[3] - x[1]).max(TINY);
            let d20 = (x[2] - x[0]).max(TINY);
            let d1 = (x[nm1] - x[n - 3]).max(TINY);
            let d2 = (x[nm2] - x[n - 4]).max(TINY);
            let d30 = (x[3] - x[0]).max(TINY);
            let d3 = (x[nm1] - x[n - 4]).max(TINY);
            c[0] = (c[2] / d31 - c[1] / d20) * d[0] * d[0] / d30;
            c[nm1] = -(c[nm2] / d1 - c[n - 3] / d2) * d[nm2] * d[nm2] / d3;
        }
        for i in 1..n {
            let t = d[i - 1] / b[i - 1];
            b[i] -= t * d[i - 1];
            c[i] -= t * c[i - 1];
        }
        c[nm1] /= b[nm1];
        for i in (0..nm1).rev() {
            c[i] = (c[i] - d[i] * c[i + 1]) / b[i];
        }
        b[nm1] = (y[nm1] - y[nm2]) / d[nm2] + d[nm2] * (c[nm2] + 2.0 * c[nm1]);
        for i in 0..nm1 {
            b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i]);
            d[i] = (c[i + 1] - c[i]) / d[i];
            c[i] *= 3.0;
        }
        c[nm1] *= 3.0;
        d[nm1] = d[nm2];
        Some(Spline { x, y, b, c, d })
    }

    /// Knots.
    pub fn knots(&self) -> (&[f64], &[f64]) {
        (&self.x, &self.y)
    }

    fn eval<D: DualNum<Primitive = f64> + Copy>(&self, x: D) -> [D; 3] {
        let n = self.x.len();
        let xr = x.re();
        if xr < self.x[0] || xr > self.x[n - 1] {
            let k = if xr < self.x[0] { 0 } else { n - 1 };
            let v = (x - self.x[k]) * self.b[k] + self.y[k];
            return [v, D::from(self.b[k]), D::zero()];
        }
        let k = interval(&self.x, xr);
        let t = x - self.x[k];
        let (b, c, d) = (self.b[k], self.c[k], self.d[k]);
        [
            t * (t * (t * d + c) + b) + self.y[k],
            t * (t * (3.0 * d) + 2.0 * c) + b,
            t * (6.0 * d) + 2.0 * c,
        ]
    }
}

/// The k with x_k ≤ v ≤ x_{k+1} (v inside the knots).
fn interval(x: &[f64], v: f64) -> usize {
    let n = x.len();
    let k = x.partition_point(|&xi| xi <= v);
    k.saturating_sub(1).min(n - 2)
}

impl Function {
    /// The identity.
    pub fn identity() -> Function {
        Function::Linear {
            slope: 1.0,
            intercept: 0.0,
        }
    }

    /// f(x), f′(x) and f″(x).
    pub fn eval<D: DualNum<Primitive = f64> + Copy>(&self, x: D) -> [D; 3] {
        match self {
            Function::Constant(c) => [D::from(*c), D::zero(), D::zero()],
            Function::Linear { slope, intercept } => {
                [x * *slope + *intercept, D::from(*slope), D::zero()]
            }
            Function::Spline(s) => s.eval(x),
            Function::PiecewiseLinear { x: xs, y } => piecewise_linear(xs, y, x),
            Function::Polynomial(c) => {
                let (mut v, mut d1, mut d2) = (D::zero(), D::zero(), D::zero());
                for &ck in c {
                    d2 = d2 * x + d1 * 2.0;
                    d1 = d1 * x + v;
                    v = v * x + ck;
                }
                [v, d1, d2]
            }
            Function::Multiplier { scale, inner } => inner.eval(x).map(|v| v * *scale),
            Function::Compose { outer, inner } => {
                let [g, g1, g2] = inner.eval(x);
                let [f, f1, f2] = outer.eval(g);
                [f, f1 * g1, f2 * g1 * g1 + f1 * g2]
            }
        }
    }

    /// f(x).
    pub fn value<D: DualNum<Primitive = f64> + Copy>(&self, x: D) -> D {
        self.eval(x)[0]
    }

    /// Whether f is a constant (its value at 0 then).
    pub fn constant(&self) -> Option<f64> {
        match self {
            Function::Constant(c) => Some(*c),
            Function::Linear { slope, intercept } if *slope == 0.0 => Some(*intercept),
            Function::Polynomial(c) if c.iter().rev().skip(1).all(|&ck| ck == 0.0) => {
                Some(c.last().copied().unwrap_or(0.0))
            }
            Function::Multiplier { scale, inner } => inner.constant().map(|c| c * scale),
            Function::Compose { outer, inner } => match outer.constant() {
                Some(c) => Some(c),
                None => inner.constant().map(|c| outer.value(c)),
            },
            _ => None,
        }
    }
}

fn piecewise_linear<D: DualNum<Primitive = f64> + Copy>(xs: &[f64], y: &[f64], x: D) -> [D; 3] {
    let n = xs.len();
    if n == 1 {
        return [D::from(y[0]), D::zero(), D::zero()];
    }
    let slope = |k: usize| (y[k + 1] - y[k]) / (xs[k + 1] - xs[k]).max(TINY);
    let xr = x.re();
    let k = if xr < xs[0] {
        0
    } else if xr > xs[n - 1] {
        n - 2
    } else {
        interval(xs, xr)
    };
    let (x0, y0) = if xr > xs[n - 1] {
        (xs[n - 1], y[n - 1])
    } else {
        (xs[k], y[k])
    };
    let s = slope(k);
    [(x - x0) * s + y0, D::from(s), D::zero()]
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::{Dual2_64, Dual64};

    fn derivatives_agree(f: &Function, xs: &[f64]) {
        for &x in xs {
            let [v, d1, d2] = f.eval(Dual2_64::from(x).derivative());
            let [_, e1, e2]: [f64; 3] = f.eval(x);
            assert!((v.v1 - e1).abs() < 1e-9 * (1.0 + e1.abs()), "f' at {x}");
            assert!((v.v2 - e2).abs() < 1e-8 * (1.0 + e2.abs()), "f'' at {x}");
            assert!((d1.re - e1).abs() < 1e-12 && (d2.re - e2).abs() < 1e-12);
            let h = 1e-5;
            let fd: f64 = (f.value(x + h) - f.value(x - h)) / (2.0 * h);
            assert!((fd - e1).abs() < 1e-6 * (1.0 + e1.abs()), "fd at {x}");
        }
    }

    #[test]
    fn simm_spline_interpolates_and_reproduces_cubics() {
        // The FMM end conditions make the spline exact on a cubic.
        let cubic = |x: f64| 0.3 - 1.2 * x + 0.5 * x * x + 0.25 * x * x * x;
        let x: Vec<f64> = vec![-1.0, -0.4, 0.1, 0.7, 1.5, 2.0];
        let y: Vec<f64> = x.iter().map(|&v| cubic(v)).collect();
        let s = Function::Spline(Spline::simm(x.clone(), y.clone()).unwrap());
        for (&xi, &yi) in x.iter().zip(&y) {
            assert!((s.value(xi) - yi).abs() < 1e-12);
        }
        for v in [-0.9, -0.1, 0.33, 1.1, 1.99] {
            assert!((s.value(v) - cubic(v)).abs() < 1e-10, "at {v}");
        }
        // linear continuation with the end slopes
        let [_, b0, _] = s.eval(-1.0 - 1e-9);
        assert!((s.value(-2.0) - (y[0] - b0)).abs() < 1e-12);
        derivatives_agree(&s, &[-0.9, 0.0, 0.5, 1.7]);
    }

    #[test]
    fn polynomial_multiplier_composition_and_piecewise_linear() {
        let p = Function::Polynomial(vec![2.0, -1.0, 0.5, 3.0]); // 2x³ − x² + x/2 + 3
        assert!((p.value(1.5_f64) - (2.0 * 3.375 - 2.25 + 0.75 + 3.0)).abs() < 1e-12);
        derivatives_agree(&p, &[-1.0, 0.3, 2.0]);
        let m = Function::Multiplier {
            scale: -0.5,
            inner: Box::new(p.clone()),
        };
        assert!((m.value(0.7_f64) + 0.5 * p.value(0.7_f64)).abs() < 1e-12);
        let c = Function::Compose {
            outer: Box::new(m.clone()),
            inner: Box::new(Function::Polynomial(vec![0.3, 1.0, -0.2])),
        };
        derivatives_agree(&c, &[-0.8, 0.1, 1.3]);
        let l = Function::PiecewiseLinear {
            x: vec![0.0, 1.0, 3.0],
            y: vec![0.0, 2.0, 1.0],
        };
        assert_eq!(l.value(0.5), 1.0);
        assert_eq!(l.value(2.0), 1.5);
        assert_eq!(l.value(4.0), 0.5);
        assert_eq!(l.value(-1.0), -2.0);
        let d: Dual64 = l.value(Dual64::from(2.0).derivative());
        assert_eq!(d.eps, -0.5);
    }
}
