//! # ocp: optimal control of human motion
//!
//! `ocp` solves multi-phase optimal control problems by Legendre-Gauss-Radau collocation, with
//! exact derivatives from dual numbers and Ipopt as the NLP solver.
#![warn(missing_docs)]

pub mod nlp;
pub mod spec;
