//! # ocp: optimal control of human motion
//!
//! `ocp` solves multi-phase optimal control problems
//!
//! ```text
//!   minimise  Σ_terms w · φ(x(t0), x(tf), t0, tf, q, p)
//!   subject to  ẋ = f(x, u, t, p),  c_L <= c(x, u, t, p) <= c_U   in every phase,
//!               q = ∫ g(x, u, t, p) dt,  b_L <= b(endpoints, q, p) <= b_U,  linkage
//! ```
//!
//! by Legendre-Gauss-Radau collocation, with exact derivatives from dual numbers and Ipopt as
//! the NLP solver. The pipeline has one module per seam:
//!
//! 1. [`spec`]: the YAML problem file as serde structs (`spec::load`);
//! 2. [`expr`]: the expression language, compiled to tapes evaluable on any dual number;
//! 3. [`problem`]: the resolved problem (`problem::resolve`);
//! 4. [`transcription`]: LGR nodes, the NLP layout, sparsity and derivatives;
//! 5. [`nlp`]: the Ipopt adapter;
//! 6. [`solution`]: trajectories, costates, output files.
#![warn(missing_docs)]
// Numeric kernels index several arrays in lockstep and pass small tuples of slices; these two
// style lints would make them harder to read, not easier.
#![allow(clippy::needless_range_loop, clippy::type_complexity)]

pub mod biomech;
pub mod driver;
#[allow(missing_docs)]
pub mod expr;
pub mod inverse;
pub mod io;
pub mod motion;
pub mod nlp;
pub mod plot;
pub mod problem;
pub mod report;
pub mod simulate;
pub mod solution;
pub mod spec;
pub mod sweep;
pub mod transcription;
