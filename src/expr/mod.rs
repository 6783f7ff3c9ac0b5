//! A small expression language for problem files.
//!
//! Users write dynamics, path constraints, costs and events as infix expressions such as
//! `v * cos(theta) - 0.5 * rho * v^2 * interp1(aero, cd, mach)`. An expression is
//!
//! 1. parsed once with [`parse`] into an [`Ast`] that keeps byte spans for error reporting,
//! 2. compiled with [`compile`] against a [`Resolver`] (which maps identifiers to input slots,
//!    constants or inlined auxiliary expressions) into a flat SSA [`Tape`],
//! 3. evaluated with [`Tape::eval`] on `f64` or on any `num-dual` type without allocating per
//!    evaluation (the workspace vector is grown on first use and reused).
//!
//! # Grammar
//!
//! ```text
//! expr    := term (('+' | '-') term)*            left-associative
//! term    := unary (('*' | '/') unary)*          left-associative
//! unary   := ('-' | '+') unary | power
//! power   := primary ('^' unary)?                right-associative, binds tighter than unary minus
//! primary := number | ident | ident '(' [expr (',' expr)*] ')' | '(' expr ')'
//! ident   := [A-Za-z_][A-Za-z0-9_]* ('.' [A-Za-z_][A-Za-z0-9_]*)*
//! number  := digits ['.' digits*] [exp] | '.' digits [exp]      exp := ('e'|'E') ['+'|'-'] digits
//! ```
//!
//! So `-x^2 == -(x^2)`, `2^-1 == 0.5`, `2^3^2 == 512`.
//!
//! # Built-ins
//!
//! Identifier `pi` (asked only after the resolver), functions `sin cos tan asin acos atan
//! atan2(y, x) sinh cosh tanh exp log sqrt abs min(a, b) max(a, b) smooth_max(a, b, eps)
//! smooth_min(a, b, eps) smooth_abs(x, eps) interp1(table, column, x)`. Function names are
//! matched against the built-ins before the resolver is asked.
//!
//! `interp1` uses a **not-a-knot** cubic spline (which reproduces cubic polynomials exactly),
//! degrading to the interpolating parabola for 3 points and to a straight line for 2 points,
//! with linear extrapolation outside the table using the end slopes.
//!
//! # Limits
//!
//! Sources longer than [`MAX_SOURCE_LEN`] bytes, more than [`MAX_NESTING`] nested
//! parentheses / calls / unary operators, or trees higher than [`MAX_HEIGHT`] (e.g. a sum of
//! more than about a thousand terms) are rejected with an error instead of risking a stack
//! overflow. Compilation (which inlines auxiliary expressions) is limited to
//! [`MAX_COMPILE_DEPTH`] levels in total.

mod compile;
mod parser;
pub(crate) mod spline;
mod tape;

#[cfg(test)]
mod tests;

pub use compile::{compile, Resolved, Resolver};
pub use parser::{parse, Ast, BinOp, Span};
pub use tape::{tanh, Tape};

/// Maximum accepted source length in bytes.
pub const MAX_SOURCE_LEN: usize = 100_000;
/// Maximum nesting of parentheses, calls and unary operators.
pub const MAX_NESTING: usize = 256;
/// Maximum height of a parsed tree (counting every operator level).
pub const MAX_HEIGHT: usize = 1000;
/// Maximum recursion depth while compiling, inlined auxiliary expressions included.
pub const MAX_COMPILE_DEPTH: usize = 1500;

/// What went wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ExprErrorKind {
    /// Malformed source text (also too deep nesting).
    Syntax,
    /// An identifier neither the resolver nor the built-ins know.
    UnknownVariable,
    /// A call neither the built-ins nor the resolver know.
    UnknownFunction,
    /// A built-in function called with the wrong number of arguments.
    WrongArity,
    /// Auxiliary expressions that (indirectly) refer to themselves.
    Cycle,
    /// An `interp1` table that is missing or not usable.
    BadTable,
    /// Anything else (limits, resolver errors, bad arguments).
    Other,
}

/// An error with the byte span it refers to. `Display` prints the message only; the caller
/// adds file, line and column (computed from `span`).
///
/// Spans refer to the source of the expression given to [`compile`]: an error inside an
/// inlined auxiliary expression points at the identifier that references it, and its message
/// is prefixed with `in definition of 'name': `.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct ExprError {
    pub kind: ExprErrorKind,
    pub span: Span,
    pub message: String,
}

impl ExprError {
    pub fn new(kind: ExprErrorKind, span: Span, message: impl Into<String>) -> Self {
        ExprError {
            kind,
            span,
            message: message.into(),
        }
    }
}
