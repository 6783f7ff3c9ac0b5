//! Controls of the starting point made consistent with its states: at every collocation point,
//! the free controls are fitted so that the guessed state trajectory satisfies the dynamics
//! there as well as it can (damped Gauss-Newton on the defects, within the control bounds).
//!
//! This is the inverse path of the mission (IFDO for musculoskeletal phases) for any ODE: the
//! default guess of a control is a constant, which leaves the dynamics of a guessed state
//! trajectory violated everywhere, and a badly violated start is where Ipopt's path becomes
//! chaotic. The hyper-sensitive benchmark (ẋ = −x³ + u over 10 000 s) from its default guess
//! took 312 iterations with the reference BLAS and 4020–8158 with OpenBLAS, walking to
//! different intermediate optima; from the fitted controls it takes 77 and 190, on the same
//! mesh history under both.

use super::Transcription;
use crate::nlp::Nlp;

/// Gauss-Newton sweeps over all points.
const SWEEPS: usize = 8;

impl Transcription {
    /// Fits the controls `free[phase][control]` of the starting point `x0` to its states (see
    /// the module documentation); the integral variables follow. Points where a sweep would
    /// raise the defects keep their controls and are damped more. Returns the largest defect
    /// (absolute) before and after, or `None` when the NLP cannot be evaluated at `x0`.
    pub fn consistent_controls(&mut self, free: &[Vec<bool>]) -> Option<(f64, f64)> {
        let (m, nnz) = (self.m, self.jacobian_nonzeros());
        let (mut jr, mut jc) = (vec![0; nnz], vec![0; nnz]);
        self.jacobian_structure(&mut jr, &mut jc);
        let blocks = self.control_blocks(free, &jr, &jc);
        if blocks.is_empty() {
            return None;
        }
        let (lo, hi) = {
            let (l, h) = self.variable_bounds_vec();
            (l.to_vec(), h.to_vec())
        };
        let mut x = self.x0.clone();
        let mut g = vec![0.0; m];
        let mut vals = vec![0.0; nnz];
        self.constraints(&x, true, &mut g).ok()?;
        let before = worst(&blocks, &g);
        let mut damping = vec![1e-8; blocks.len()];
        for _ in 0..SWEEPS {
            self.jacobian_values(&x, true, &mut vals).ok()?;
            let steps: Vec<Vec<f64>> = blocks
                .iter()
                .zip(&damping)
                .map(|(b, &d)| b.step(&vals, &g, d))
                .collect();
            let mut trial = x.clone();
            for (b, s) in blocks.iter().zip(&steps) {
                for (&v, &dv) in b.cols.iter().zip(s) {
                    trial[v] = (trial[v] + dv).clamp(lo[v], hi[v].max(lo[v]));
                }
            }
            let mut gt = vec![0.0; m];
            if self.constraints(&trial, true, &mut gt).is_err() {
                damping.iter_mut().for_each(|d| *d *= 100.0);
                continue;
            }
            // keep each point's step only where its defects went down; a point's defects
            // depend on its own controls only, so its rows of `gt` are those at the new `x`
            for (k, b) in blocks.iter().enumerate() {
                if b.norm(&gt) < b.norm(&g) {
                    for &v in &b.cols {
                        x[v] = trial[v];
                    }
                    for &r in &b.rows {
                        g[r] = gt[r];
                    }
                    damping[k] = (damping[k] * 0.1).max(1e-12);
                } else {
                    damping[k] *= 100.0;
                }
            }
        }
        let after = worst(&blocks, &g);
        self.x0 = x;
        self.init_integral_guesses();
        Some((before, after))
    }

    /// The (defect rows, control columns) of every collocation point with free controls, with
    /// the Jacobian nonzeros (`jr`, `jc`) that join them.
    fn control_blocks(&self, free: &[Vec<bool>], jr: &[usize], jc: &[usize]) -> Vec<Block> {
        let mut blocks = Vec::new();
        for (lay, free) in self.phases.iter().zip(free) {
            if !free.iter().any(|&f| f) {
                continue;
            }
            for (k, points) in lay.colloc.iter().enumerate() {
                for (i, &p) in points.iter().enumerate() {
                    let first = lay.defect_rows[k][i];
                    let cols: Vec<usize> = (0..lay.nu)
                        .filter(|&c| free.get(c).copied().unwrap_or(false))
                        .filter_map(|c| lay.control_var(p, c))
                        .collect();
                    if !cols.is_empty() {
                        blocks.push(Block {
                            rows: (first..first + lay.nx).collect(),
                            cols,
                            entries: Vec::new(),
                        });
                    }
                }
            }
        }
        let mut by_row = std::collections::HashMap::new();
        for (b, block) in blocks.iter().enumerate() {
            for (i, &r) in block.rows.iter().enumerate() {
                by_row.insert(r, (b, i));
            }
        }
        for (k, (r, c)) in jr.iter().zip(jc).enumerate() {
            if let Some(&(b, i)) = by_row.get(r) {
                if let Some(j) = blocks[b].cols.iter().position(|x| x == c) {
                    blocks[b].entries.push((k, i, j));
                }
            }
        }
        blocks
    }
}

/// One collocation point: its defect rows, its free control columns and the Jacobian
/// nonzeros between them (nonzero index, row in `rows`, column in `cols`).
struct Block {
    rows: Vec<usize>,
    cols: Vec<usize>,
    entries: Vec<(usize, usize, usize)>,
}

impl Block {
    /// The damped Gauss-Newton step of the controls: (AᵀA + d·(1 + max diag) I) du = −Aᵀg,
    /// with A = ∂(defects)/∂(controls) of this point.
    fn step(&self, vals: &[f64], g: &[f64], d: f64) -> Vec<f64> {
        let (nr, nc) = (self.rows.len(), self.cols.len());
        let mut a = vec![0.0; nr * nc];
        for &(k, i, j) in &self.entries {
            a[i * nc + j] += vals[k];
        }
        let mut n = vec![0.0; nc * nc];
        let mut rhs = vec![0.0; nc];
        for i in 0..nr {
            let gi = g[self.rows[i]];
            for j in 0..nc {
                rhs[j] -= a[i * nc + j] * gi;
                for l in 0..nc {
                    n[j * nc + l] += a[i * nc + j] * a[i * nc + l];
                }
            }
        }
        let diag = (0..nc).map(|j| n[j * nc + j]).fold(0.0, f64::max);
        for j in 0..nc {
            n[j * nc + j] += d * (1.0 + diag);
        }
        crate::biomech::multibody::solve_in_place(&mut n, &mut rhs, nc);
        if rhs.iter().all(|v| v.is_finite()) {
            rhs
        } else {
            vec![0.0; nc]
        }
    }

    /// The largest defect of this point.
    fn norm(&self, g: &[f64]) -> f64 {
        self.rows.iter().map(|&r| g[r].abs()).fold(0.0, f64::max)
    }
}

/// The largest defect over all blocks.
fn worst(blocks: &[Block], g: &[f64]) -> f64 {
    blocks.iter().map(|b| b.norm(g)).fold(0.0, f64::max)
}
