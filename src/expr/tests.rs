use std::collections::HashMap;
use std::f64::consts::PI;

use num_dual::{Dual2SVec64, DualSVec64};
use proptest::prelude::*;

use super::*;

// ---------------------------------------------------------------------------------------------
// test resolver

struct Res {
    vars: HashMap<&'static str, usize>,
    consts: HashMap<&'static str, f64>,
    aux: HashMap<&'static str, Ast>,
    tables: HashMap<(&'static str, &'static str), (Vec<f64>, Vec<f64>)>,
}

fn cubic(x: f64) -> f64 {
    1.0 + 2.0 * x - 0.5 * x * x + 0.3 * x * x * x
}

fn cubic_slope(x: f64) -> f64 {
    2.0 - x + 0.9 * x * x
}

impl Res {
    fn new() -> Self {
        let vars = HashMap::from([("x", 0), ("y", 1), ("z", 2), ("w", 7)]);
        let consts = HashMap::from([("c", 2.5), ("g", 9.81)]);
        let mut aux = HashMap::new();
        for (name, src) in [
            ("a1", "x*y"),
            ("a2", "sin(a1) + z"),
            ("a3", "a1 + 1"),
            ("p", "q + 1"),
            ("q", "2*p"),
            ("r", "r + 1"),
            ("bad", "foo + 1"),
        ] {
            aux.insert(name, parse(src).unwrap());
        }
        let mut tables = HashMap::new();
        let xs = vec![0.0, 0.5, 1.2, 2.0, 3.0, 4.5, 5.0];
        let ys = xs.iter().map(|&x| cubic(x)).collect();
        tables.insert(("poly", "p"), (xs, ys));
        let xs: Vec<f64> = (0..=8).map(|i| i as f64 * 0.25).collect();
        let ys = xs.iter().map(|&x: &f64| (2.0 * x).cos() + x).collect();
        tables.insert(("aero", "cd"), (xs, ys));
        tables.insert(("lin", "v"), (vec![1.0, 3.0], vec![2.0, 6.0]));
        tables.insert(("par", "q"), (vec![0.0, 1.0, 3.0], vec![1.0, 2.0, 7.0]));
        tables.insert(("badt", "dup"), (vec![0.0, 1.0, 1.0], vec![1.0, 2.0, 3.0]));
        tables.insert(("badt", "one"), (vec![0.0], vec![1.0]));
        Res {
            vars,
            consts,
            aux,
            tables,
        }
    }
}

impl Resolver for Res {
    fn ident(&self, name: &str) -> Option<Resolved<'_>> {
        if let Some(&s) = self.vars.get(name) {
            return Some(Resolved::Input(s));
        }
        if let Some(&c) = self.consts.get(name) {
            return Some(Resolved::Constant(c));
        }
        self.aux.get(name).map(|ast| Resolved::Inline {
            name: name.to_string(),
            ast,
        })
    }

    fn call(&self, name: &str, args: &[Ast]) -> Result<Option<Resolved<'_>>, String> {
        match name {
            "initial" => match args {
                [Ast::Ident { name, .. }] => match self.vars.get(name.as_str()) {
                    Some(&s) => Ok(Some(Resolved::Input(10 + s))),
                    None => Err(format!("initial: '{name}' is not a state")),
                },
                _ => Err("initial takes one state name".to_string()),
            },
            "p1.final" => Ok(Some(Resolved::Input(20))),
            _ => Ok(None),
        }
    }

    fn table(&self, table: &str, column: &str) -> Option<(Vec<f64>, Vec<f64>)> {
        self.tables.get(&(table, column)).cloned()
    }
    fn table2(&self, table: &str, column: &str) -> Option<(Vec<f64>, Vec<f64>, Vec<f64>)> {
        // "bicubic": z = bicubic(x, y) on a 5 × 4 grid, rows shuffled; "tiny": 1 × 2 values
        let (xs, ys) = ([0.0, 0.4, 1.0, 1.5, 2.5], [-1.0, 0.0, 0.5, 2.0]);
        let mut rows: Vec<(f64, f64)> = Vec::new();
        for j in [2, 0, 3, 1] {
            for i in [4, 1, 0, 3, 2] {
                rows.push((xs[i], ys[j]));
            }
        }
        match (table, column) {
            ("grid", "z") => Some((
                rows.iter().map(|r| r.0).collect(),
                rows.iter().map(|r| r.1).collect(),
                rows.iter().map(|&(x, y)| bicubic(x, y)).collect(),
            )),
            ("grid", "holes") => Some((vec![0.0, 1.0, 0.0], vec![0.0, 0.0, 1.0], vec![1.0; 3])),
            _ => None,
        }
    }
}

struct Empty;
impl Resolver for Empty {
    fn ident(&self, _: &str) -> Option<Resolved<'_>> {
        None
    }
}

const X: f64 = 0.3;
const Y: f64 = 0.7;
const Z: f64 = 0.5;

fn point() -> Vec<f64> {
    let mut v = vec![0.0; 21];
    v[0] = X;
    v[1] = Y;
    v[2] = Z;
    v[7] = -1.5;
    v[10] = 4.0;
    v[20] = 8.0;
    v
}

fn tape(src: &str) -> Tape {
    compile(&parse(src).unwrap(), &Res::new()).unwrap_or_else(|e| panic!("{src}: {e}"))
}

fn ev(src: &str) -> f64 {
    tape(src).eval_f64(&point())
}

fn compile_err(src: &str) -> ExprError {
    match compile(&parse(src).unwrap(), &Res::new()) {
        Ok(_) => panic!("{src}: compiled but should not"),
        Err(e) => e,
    }
}

fn parse_err(src: &str) -> ExprError {
    match parse(src) {
        Ok(ast) => panic!("{src}: parsed as {ast:?}"),
        Err(e) => e,
    }
}

fn num(src: &str) -> f64 {
    compile(&parse(src).unwrap(), &Empty).unwrap().eval_f64(&[])
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * a.abs().max(b.abs()).max(1.0)
}

macro_rules! assert_close {
    ($a:expr, $b:expr) => {
        assert_close!($a, $b, 1e-12)
    };
    ($a:expr, $b:expr, $tol:expr) => {{
        let (a, b) = ($a, $b);
        assert!(
            close(a, b, $tol),
            "{} = {a} but expected {b}",
            stringify!($a)
        );
    }};
}

// ---------------------------------------------------------------------------------------------
// parsing

#[test]
fn precedence_and_associativity() {
    assert_eq!(num("2^3^2"), 512.0);
    assert_eq!(num("-2^2"), -4.0);
    assert_eq!(num("2^-1"), 0.5);
    assert_eq!(num("2^-1^2"), 0.5);
    assert_eq!(num("1-2-3"), -4.0);
    assert_eq!(num("8/4/2"), 1.0);
    assert_eq!(num("2*3+4*5"), 26.0);
    assert_eq!(num("2+3*4^2"), 50.0);
    assert_eq!(num("(1+2)*3"), 9.0);
    assert_eq!(num("+3 - -2"), 5.0);
    assert_eq!(num("-(2)^2"), -4.0);
    assert_eq!(num("(-2)^2"), 4.0);
    assert_eq!(num("2*-3"), -6.0);
    assert_eq!(num(" 1 \n+\t2 "), 3.0);
}

#[test]
fn precedence_is_structural_too() {
    // -x^2 is Neg(Pow(x, 2))
    match parse("-x^2").unwrap() {
        Ast::Neg { operand, span } => {
            assert_eq!(span, Span::new(0, 4));
            assert!(matches!(*operand, Ast::Binary { op: BinOp::Pow, .. }));
        }
        other => panic!("{other:?}"),
    }
    // variables go through the tape, not just constant folding
    assert_close!(ev("-x^2"), -X * X);
    assert_close!(ev("x-y-z"), X - Y - Z);
    assert_close!(ev("x/y/z"), X / Y / Z);
    assert_close!(ev("z^y^x"), Z.powf(Y.powf(X)));
}

#[test]
fn numbers() {
    assert_eq!(num("1"), 1.0);
    assert_eq!(num("2.5"), 2.5);
    assert_eq!(num(".5"), 0.5);
    assert_eq!(num("3."), 3.0);
    assert_eq!(num("1e-3"), 1e-3);
    assert_eq!(num("2.5E+4"), 2.5e4);
    assert_eq!(num("3.e1"), 30.0);
    assert_eq!(num("7E2"), 700.0);
    let e = parse_err("1e");
    assert_eq!(e.kind, ExprErrorKind::Syntax);
    assert_eq!(e.span.start, 0);
    assert!(e.message.contains("malformed number"), "{}", e.message);
    let e = parse_err("2 * 1e+");
    assert_eq!(e.span.start, 4);
    assert!(parse_err("1e999").message.contains("out of range"));
}

#[test]
fn dotted_identifiers_and_calls() {
    let ast = parse("p1.final(m) + burn1.tf * obs.tau").unwrap();
    let Ast::Binary { op, lhs, rhs, .. } = ast else {
        panic!()
    };
    assert_eq!(op, BinOp::Add);
    match *lhs {
        Ast::Call {
            name,
            name_span,
            args,
            span,
        } => {
            assert_eq!(name, "p1.final");
            assert_eq!(name_span, Span::new(0, 8));
            assert_eq!(span, Span::new(0, 11));
            assert_eq!(
                args,
                vec![Ast::Ident {
                    name: "m".into(),
                    span: Span::new(9, 10)
                }]
            );
        }
        other => panic!("{other:?}"),
    }
    let Ast::Binary { lhs, rhs, .. } = *rhs else {
        panic!()
    };
    assert_eq!(
        *lhs,
        Ast::Ident {
            name: "burn1.tf".into(),
            span: Span::new(14, 22)
        }
    );
    assert_eq!(
        *rhs,
        Ast::Ident {
            name: "obs.tau".into(),
            span: Span::new(25, 32)
        }
    );
    // numbers carry spans
    assert_eq!(
        parse("  4.5").unwrap(),
        Ast::Number {
            value: 4.5,
            span: Span::new(2, 5)
        }
    );
    // calls without arguments parse (and then are unknown)
    assert!(matches!(parse("f()").unwrap(), Ast::Call { args, .. } if args.is_empty()));
    // a trailing dot is not part of a name
    assert_eq!(parse_err("x.").span.start, 1);
}

#[test]
fn syntax_error_offsets() {
    let cases: &[(&str, usize, &str)] = &[
        ("1 +", 3, "end of input"),
        ("(1", 0, "never closed"),
        ("1 2", 2, "after a complete expression"),
        ("sin(", 4, "end of input"),
        ("x $ y", 2, "unexpected character '$'"),
        ("", 0, "empty"),
        ("   ", 0, "empty"),
        (")", 0, "')'"),
        ("1)", 1, "unbalanced"),
        ("f(1,)", 4, "')'"),
        ("f(1 2)", 4, "expected ',' or ')'"),
        ("sin(1", 5, "never closed"),
        ("(1 2)", 3, "expected ')'"),
        ("2 * * 3", 4, "'*'"),
        ("x ° 2", 2, "'°'"),
    ];
    for &(src, offset, text) in cases {
        let e = parse_err(src);
        assert_eq!(e.kind, ExprErrorKind::Syntax, "{src}");
        assert_eq!(e.span.start, offset, "{src}: {}", e.message);
        assert!(e.message.contains(text), "{src}: {}", e.message);
        assert_eq!(e.to_string(), e.message);
    }
}

#[test]
fn deep_nesting_is_an_error_not_a_crash() {
    let src = format!("{}1{}", "(".repeat(10_000), ")".repeat(10_000));
    let e = parse_err(&src);
    assert_eq!(e.kind, ExprErrorKind::Syntax);
    assert!(e.message.contains("nested too deeply"), "{}", e.message);
    assert_eq!(e.span.start, MAX_NESTING);
    let e = parse_err(&"-".repeat(10_000));
    assert_eq!(e.kind, ExprErrorKind::Syntax);
    let e = parse_err(&format!("{}2", "2^".repeat(5_000)));
    assert_eq!(e.kind, ExprErrorKind::Syntax);
    let e = parse_err(&format!("{}x", "sin(".repeat(5_000)));
    assert_eq!(e.kind, ExprErrorKind::Syntax);
    // a long flat chain builds a deep left-nested tree: also bounded
    let e = parse_err(&format!("{}1", "1+".repeat(40_000)));
    assert!(e.message.contains("too deeply nested"), "{}", e.message);
    // just within the limits works
    let src = format!("{}1{}", "(".repeat(200), ")".repeat(200));
    assert_eq!(num(&src), 1.0);
    let src = format!("{}1", "1+".repeat(900));
    assert_eq!(num(&src), 901.0);
    let src = format!("{}x", "x+".repeat(900));
    assert_close!(ev(&src), 901.0 * X);
    // too long
    let e = parse_err(&"1".repeat(MAX_SOURCE_LEN + 1));
    assert_eq!(e.kind, ExprErrorKind::Other);
}

#[test]
fn compile_depth_through_aux_chain_is_bounded() {
    // 40 aux levels of height ~ 900 each: the compile-depth guard must stop it cleanly
    struct Chain(Vec<Ast>);
    impl Resolver for Chain {
        fn ident(&self, name: &str) -> Option<Resolved<'_>> {
            let i: usize = name.strip_prefix('v')?.parse().ok()?;
            if i == 0 {
                return Some(Resolved::Input(0));
            }
            self.0.get(i - 1).map(|ast| Resolved::Inline {
                name: name.to_string(),
                ast,
            })
        }
    }
    let asts = (1..=40)
        .map(|i| parse(&format!("v{}{}", i - 1, "+1".repeat(900))).unwrap())
        .collect();
    let r = Chain(asts);
    let e = compile(&parse("v40").unwrap(), &r).unwrap_err();
    assert_eq!(e.kind, ExprErrorKind::Other);
    assert!(e.message.contains("too deeply nested"), "{}", e.message);
    // a short chain is fine
    let t = compile(&parse("v1").unwrap(), &r).unwrap();
    assert_eq!(t.eval_f64(&[2.0]), 902.0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]
    #[test]
    fn parser_never_panics(src in "[-+*/^() .,0-9a-z_$eE]{0,40}") {
        if let Ok(ast) = parse(&src) {
            let _ = compile(&ast, &Res::new());
        }
    }
}

// ---------------------------------------------------------------------------------------------
// values

#[test]
fn builtin_values() {
    let cases: &[(&str, f64)] = &[
        ("sin(x)", X.sin()),
        ("cos(x)", X.cos()),
        ("tan(x)", X.tan()),
        ("asin(x)", X.asin()),
        ("acos(x)", X.acos()),
        ("atan(x)", X.atan()),
        ("atan2(y, x)", Y.atan2(X)),
        ("atan2(y, -x)", Y.atan2(-X)),
        ("atan2(-y, -x)", (-Y).atan2(-X)),
        ("atan2(x, -y)", X.atan2(-Y)),
        ("atan2(-x, y)", (-X).atan2(Y)),
        ("atan2(y, 0*x)", PI / 2.0),
        ("atan2(0*y, -x)", PI),
        ("sinh(x)", X.sinh()),
        ("cosh(x)", X.cosh()),
        ("tanh(x)", X.tanh()),
        ("exp(x)", X.exp()),
        ("log(x)", X.ln()),
        ("sqrt(x)", X.sqrt()),
        ("abs(x - y)", (X - Y).abs()),
        ("abs(w)", 1.5),
        ("min(x, y)", X),
        ("min(y, x)", X),
        ("max(x, y)", Y),
        ("max(w, z)", Z),
        (
            "smooth_max(x, y, 0.1)",
            (X + Y + ((X - Y).powi(2) + 0.01).sqrt()) / 2.0,
        ),
        (
            "smooth_min(x, y, z)",
            (X + Y - ((X - Y).powi(2) + Z * Z).sqrt()) / 2.0,
        ),
        ("smooth_abs(w, 2)", 2.5),
        ("pi", PI),
        ("2*pi/3", 2.0 * PI / 3.0),
        ("c*x + g", 2.5 * X + 9.81),
        ("x^2", X * X),
        ("x^-2", 1.0 / (X * X)),
        ("x^0.5", X.sqrt()),
        ("x^2.5", X.powf(2.5)),
        ("x^y", X.powf(Y)),
        ("2^x", 2f64.powf(X)),
        ("(0-2)^z", f64::NAN), // variable exponent on a negative base
        ("x^0", 1.0),
        ("x^1", X),
        ("w^3", -3.375),
        ("1/x", 1.0 / X),
        ("2-x", 2.0 - X),
        ("x/4", X / 4.0),
        ("0-x", -X),
        ("initial(x) + p1.final(m)", 12.0),
    ];
    for &(src, want) in cases {
        let got = ev(src);
        if want.is_nan() {
            assert!(got.is_nan(), "{src} = {got}");
        } else {
            assert!(close(got, want, 1e-13), "{src} = {got}, expected {want}");
        }
    }
    // constant arguments are folded with the same functions
    for (src, want) in [
        ("sin(1)", 1f64.sin()),
        ("atan2(1, -1)", 0.75 * PI),
        ("atan2(-1, -1)", -0.75 * PI),
        ("max(1, 2) + min(1, 2)", 3.0),
        ("smooth_max(1, 2, 0.5)", (3.0 + 1.25f64.sqrt()) / 2.0),
        ("smooth_abs(-3, 4)", 5.0),
        ("log(exp(2))", 2.0),
    ] {
        assert_close!(num(src), want);
    }
}

#[test]
fn interp1_reproduces_cubics_and_extrapolates_linearly() {
    for &x in &[0.0, 0.1, 0.5, 0.77, 1.2, 1.9, 2.0, 2.5, 3.3, 4.49, 4.9, 5.0] {
        let mut p = point();
        p[0] = x;
        let got = tape("interp1(poly, p, x)").eval_f64(&p);
        assert_close!(got, cubic(x), 1e-12);
    }
    for &x in &[-1.0, -0.01, 5.01, 7.0] {
        let mut p = point();
        p[0] = x;
        let (x0, x1) = (0.0, 5.0);
        let want = if x < x0 {
            cubic(x0) + cubic_slope(x0) * (x - x0)
        } else {
            cubic(x1) + cubic_slope(x1) * (x - x1)
        };
        assert_close!(tape("interp1(poly, p, x)").eval_f64(&p), want, 1e-12);
    }
    // constant argument: folded
    let t = tape("interp1(poly, p, 2.5)");
    assert_eq!(t.len(), 1);
    assert_close!(t.eval_f64(&[]), cubic(2.5));
    // 3 points: the parabola 1 + 0.5 x + 0.5 x^2 through (0,1), (1,2), (3,10)
    for &x in &[0.0, 0.5, 2.0, 3.0] {
        let mut p = point();
        p[0] = x;
        assert_close!(
            tape("interp1(par, q, x)").eval_f64(&p),
            1.0 + 0.5 * x + 0.5 * x * x
        );
    }
    // 2 points: a straight line everywhere, compiled to affine ops
    let t = tape("interp1(lin, v, x)");
    assert!(t.is_affine());
    assert_close!(t.eval_f64(&point()), 2.0 * X);
}

#[test]
fn interp1_errors() {
    let e = compile_err("interp1(badt, dup, x)");
    assert_eq!(e.kind, ExprErrorKind::BadTable);
    assert!(e.message.contains("strictly increasing"), "{}", e.message);
    assert_eq!(e.span, Span::new(8, 17));
    let e = compile_err("interp1(badt, one, x)");
    assert_eq!(e.kind, ExprErrorKind::BadTable);
    assert!(e.message.contains("at least 2"), "{}", e.message);
    let e = compile_err("interp1(aero, nope, x)");
    assert_eq!(e.kind, ExprErrorKind::BadTable);
    assert!(e.message.contains("'nope'"), "{}", e.message);
    let e = compile_err("interp1(aero, 1, x)");
    assert_eq!(e.kind, ExprErrorKind::BadTable);
    assert_eq!(e.span, Span::new(14, 15));
    let e = compile_err("interp1(aero, cd)");
    assert_eq!(e.kind, ExprErrorKind::WrongArity);
    assert_eq!(e.message, "interp1 takes 3 arguments, got 2");
}

#[test]
fn aux_inlining_and_caching() {
    assert_close!(ev("a1"), X * Y);
    assert_close!(ev("a2 * a3"), ((X * Y).sin() + Z) * (X * Y + 1.0));
    // a1 is compiled once: Input x, Input y, Mul, Add
    assert_eq!(tape("a1 + a1").len(), 4);
    assert_eq!(tape("x + x").len(), 2);
}

#[test]
fn cycles() {
    let e = compile_err("1 + p");
    assert_eq!(e.kind, ExprErrorKind::Cycle);
    assert_eq!(e.message, "cyclic definition: p -> q -> p");
    assert_eq!(e.span, Span::new(4, 5));
    let e = compile_err("q");
    assert_eq!(e.message, "cyclic definition: q -> p -> q");
    let e = compile_err("x * r");
    assert_eq!(e.message, "cyclic definition: r -> r");
    assert_eq!(e.span, Span::new(4, 5));
}

/// A constant smoothing width of 0 (or less) would give NaN derivatives where the arguments
/// meet: an error at the width, naming the exact function to use instead.
#[test]
fn a_smoothing_width_must_be_positive() {
    let e = compile_err("1 + smooth_abs(x, 0)");
    assert_eq!(e.kind, ExprErrorKind::Other);
    assert_eq!(e.span, Span::new(18, 19));
    assert_eq!(
        e.message,
        "smooth_abs: the smoothing width must be a positive number, got 0; for the exact function use abs"
    );
    let e = compile_err("smooth_max(x, y, -0.1)");
    assert!(
        e.message
            .contains("got -0.1; for the exact function use max"),
        "{}",
        e.message
    );
    let e = compile_err("smooth_min(x, y, 0*2)");
    assert!(e.message.contains("use min"), "{}", e.message);
    assert!(compile(&parse("smooth_abs(x, y)").unwrap(), &Res::new()).is_ok());
}

#[test]
fn unknown_names_and_arity() {
    let e = compile_err("x + foo");
    assert_eq!(e.kind, ExprErrorKind::UnknownVariable);
    assert_eq!(e.message, "unknown variable 'foo'");
    assert_eq!(e.span, Span::new(4, 7));
    let e = compile_err("2 * foo(x)");
    assert_eq!(e.kind, ExprErrorKind::UnknownFunction);
    assert_eq!(e.message, "unknown function 'foo'");
    assert_eq!(e.span, Span::new(4, 7));
    let e = compile_err("sin(x, y)");
    assert_eq!(e.kind, ExprErrorKind::WrongArity);
    assert_eq!(e.message, "sin takes 1 argument, got 2");
    assert_eq!(e.span, Span::new(0, 9));
    let e = compile_err("atan2(x)");
    assert_eq!(e.message, "atan2 takes 2 arguments, got 1");
    let e = compile_err("smooth_max(x, y)");
    assert_eq!(e.message, "smooth_max takes 3 arguments, got 2");
    // errors inside an aux point at the reference and name the definition
    let e = compile_err("2*bad");
    assert_eq!(e.kind, ExprErrorKind::UnknownVariable);
    assert_eq!(e.span, Span::new(2, 5));
    assert_eq!(e.message, "in definition of 'bad': unknown variable 'foo'");
    // resolver call errors
    let e = compile_err("initial(3)");
    assert_eq!(e.kind, ExprErrorKind::Other);
    assert_eq!(e.message, "initial takes one state name");
    // built-in function names win over the resolver; resolver identifiers win over pi
    struct PiRes;
    impl Resolver for PiRes {
        fn ident(&self, name: &str) -> Option<Resolved<'_>> {
            (name == "pi").then_some(Resolved::Constant(3.0))
        }
        fn call(&self, _: &str, _: &[Ast]) -> Result<Option<Resolved<'_>>, String> {
            Ok(Some(Resolved::Constant(42.0)))
        }
    }
    let t = compile(&parse("pi + sin(0) + other(1)").unwrap(), &PiRes).unwrap();
    assert_eq!(t.eval_f64(&[]), 45.0);
}

#[test]
fn constant_folding() {
    let t = tape("2*pi/3 + c^2 - sqrt(g)");
    assert_eq!(t.len(), 1);
    assert_eq!(
        t.as_constant(),
        Some(2.0 * PI / 3.0 + 6.25 - 9.81f64.sqrt())
    );
    assert!(t.inputs().is_empty());
    assert!(t.is_affine());
    // x^0 drops x (dead code eliminated)
    let t = tape("y * x^0");
    assert_eq!(t.inputs(), &[1]);
    assert_eq!(t.len(), 1);
    assert_close!(t.eval_f64(&point()), Y);
}

// ---------------------------------------------------------------------------------------------
// structure

#[test]
fn structural_patterns() {
    let cases: &[(&str, &[usize], &[(usize, usize)])] = &[
        ("x*y", &[0, 1], &[(1, 0)]),
        ("x+y", &[0, 1], &[]),
        ("x - 3*y + c*w", &[0, 1, 7], &[]),
        ("sin(x*y)", &[0, 1], &[(0, 0), (1, 0), (1, 1)]),
        ("x/y", &[0, 1], &[(1, 0), (1, 1)]),
        ("x/c", &[0], &[]),
        ("c/x", &[0], &[(0, 0)]),
        ("c*x", &[0], &[]),
        ("x^2", &[0], &[(0, 0)]),
        ("x*x", &[0], &[(0, 0)]),
        ("x*y + z", &[0, 1, 2], &[(1, 0)]),
        ("(x*y)/z", &[0, 1, 2], &[(1, 0), (2, 0), (2, 1), (2, 2)]),
        ("x*(y+z)", &[0, 1, 2], &[(1, 0), (2, 0)]),
        ("interp1(aero, cd, x)", &[0], &[(0, 0)]),
        (
            "interp1(aero, cd, x + y)",
            &[0, 1],
            &[(0, 0), (1, 0), (1, 1)],
        ),
        ("interp1(lin, v, x + y)", &[0, 1], &[]),
        ("abs(x - y) + min(x, z) + max(y, w)", &[0, 1, 2, 7], &[]),
        ("abs(x*y)", &[0, 1], &[(1, 0)]),
        ("exp(x) + y", &[0, 1], &[(0, 0)]),
        ("x^y", &[0, 1], &[(0, 0), (1, 0), (1, 1)]),
        ("2^x", &[0], &[(0, 0)]),
        ("w*x", &[0, 7], &[(7, 0)]),
        ("initial(x) * x", &[0, 10], &[(10, 0)]),
        ("0*x", &[0], &[]),
        ("a1 + a1", &[0, 1], &[(1, 0)]),
    ];
    for &(src, inputs, pairs) in cases {
        let t = tape(src);
        assert_eq!(t.inputs(), inputs, "inputs of {src}");
        assert_eq!(t.hessian_pairs(), pairs, "hessian pairs of {src}");
        assert_eq!(t.is_affine(), pairs.is_empty(), "{src}");
        assert_eq!(t.min_inputs(), inputs.last().map_or(0, |s| s + 1));
    }
}

#[test]
fn tape_is_plain_data() {
    fn check<T: Clone + std::fmt::Debug + Send + Sync + 'static>() {}
    check::<Tape>();
    check::<Ast>();
    check::<ExprError>();
    assert_eq!(std::mem::size_of::<tape::Op>(), 16);
}

#[test]
fn eval_does_not_allocate_after_first_call() {
    let t = tape("sin(x*y) + interp1(aero, cd, z) * a2 / (1 + x^2)");
    let mut p = point();
    let mut ws: Vec<f64> = Vec::new();
    let first = t.eval(&p, &mut ws);
    assert_close!(first, t.eval_f64(&p));
    let (cap, ptr) = (ws.capacity(), ws.as_ptr());
    assert!(cap >= t.len());
    for k in 0..100 {
        p[0] = k as f64 * 0.01;
        t.eval(&p, &mut ws);
        assert_eq!(ws.capacity(), cap);
        assert_eq!(ws.as_ptr(), ptr);
    }
    // same for duals
    let pd: Vec<DualSVec64<3>> = p.iter().map(|&v| DualSVec64::from_re(v)).collect();
    let mut wsd = Vec::new();
    t.eval(&pd, &mut wsd);
    let (cap, ptr) = (wsd.capacity(), wsd.as_ptr());
    for _ in 0..10 {
        t.eval(&pd, &mut wsd);
        assert_eq!((wsd.capacity(), wsd.as_ptr()), (cap, ptr));
    }
    // and a workspace shared by tapes of different lengths only grows
    let small = tape("x + 1");
    let ptr = ws.as_ptr();
    small.eval(&p, &mut ws);
    assert_eq!((ws.capacity(), ws.as_ptr()), (cap, ptr));
}

// ---------------------------------------------------------------------------------------------
// derivatives

/// Expressions in x, y, z (slots 0, 1, 2), all smooth for x, y, z in [0.2, 0.9] away from the
/// kinks excluded in the property tests.
const DERIV_EXPRS: &[&str] = &[
    "x*y + z",
    "x/y - z^3 + 2^-1*y",
    "sin(x)*cos(y) + tan(z)",
    "asin(x) + acos(y)*atan(z)",
    "atan2(y, x - 0.5) + atan2(x - 0.55, z - 0.5)",
    "sinh(x*y) + cosh(z)*tanh(x)",
    "exp(x*z) + log(y)",
    "sqrt(x + y*z)",
    "abs(x - y)*z",
    "min(x, y) + max(x*z, y)",
    "smooth_max(x, y, 0.1) + smooth_min(x*y, z, z)",
    // width ≥ 0.07: the Hessian check's step (1e-4) is accurate to 1e-4 only where the
    // curvature scale is well above it (with 0.05*z ≥ 0.01 a random point failed by 1.3e-4)
    "smooth_abs(x - y, 0.05 + 0.1*z)",
    "interp1(aero, cd, x + y) * z",
    "interp1(poly, p, 3*x*y)",
    "x^y + 2^(x*y) + z^2.5*y^-2",
    "-x^2 + pi*x/3 - 1/z",
    "a2 * a3",
    "(x*y)/z + c/x - x/c",
];

fn grad3(t: &Tape, x: [f64; 3]) -> (f64, [f64; 3]) {
    let (f, g) = num_dual::gradient(
        |v| {
            let xs: Vec<DualSVec64<3>> = v.iter().copied().collect();
            t.eval(&xs, &mut Vec::new())
        },
        &x.into(),
    );
    (f, g.into())
}

fn hess3(t: &Tape, x: [f64; 3]) -> (f64, [f64; 3], [[f64; 3]; 3]) {
    let (f, g, h) = num_dual::hessian(
        |v| {
            let xs: Vec<Dual2SVec64<3>> = v.iter().copied().collect();
            t.eval(&xs, &mut Vec::new())
        },
        &x.into(),
    );
    let mut hh = [[0.0; 3]; 3];
    for (i, row) in hh.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = h[(i, j)];
        }
    }
    (f, g.into(), hh)
}

fn f3(t: &Tape, x: [f64; 3]) -> f64 {
    t.eval_f64(&x)
}

fn shifted(x: [f64; 3], i: usize, di: f64, j: usize, dj: f64) -> [f64; 3] {
    let mut y = x;
    y[i] += di;
    y[j] += dj;
    y
}

fn kink_free(x: f64, y: f64, z: f64) -> bool {
    // off the kinks of the abs/min/max terms and off the branch cut of atan2(x - 0.55, z - 0.5)
    // (a jump of 2π where x = 0.55 and z < 0.5), which no finite difference can straddle
    let off_cut = z > 0.5 || (x - 0.55).abs() > 1e-3;
    (x - y).abs() > 1e-3 && (x * z - y).abs() > 1e-3 && off_cut
}

fn unit() -> impl Strategy<Value = f64> {
    0.2..0.9f64
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn gradients_match_finite_differences(x in unit(), y in unit(), z in unit()) {
        prop_assume!(kink_free(x, y, z));
        let p = [x, y, z];
        for src in DERIV_EXPRS {
            let t = tape(src);
            let (f, g) = grad3(&t, p);
            let f64val = f3(&t, p);
            prop_assert!(close(f, f64val, 1e-12), "{}: value {} vs dual {}", src, f64val, f);
            for i in 0..3 {
                let h = 1e-6;
                let fd = (f3(&t, shifted(p, i, h, i, 0.0)) - f3(&t, shifted(p, i, -h, i, 0.0))) / (2.0 * h);
                prop_assert!(close(g[i], fd, 1e-6), "{}: d/dx{} = {} but FD {}", src, i, g[i], fd);
            }
        }
    }

    #[test]
    fn hessians_match_finite_differences(x in unit(), y in unit(), z in unit()) {
        prop_assume!(kink_free(x, y, z));
        // the finite-difference step (1e-4) needs curvature that does not blow up within it:
        // stay 0.1 away from the singular point of atan2(x - 0.55, z - 0.5)
        prop_assume!((x - 0.55).hypot(z - 0.5) > 0.1);
        let p = [x, y, z];
        for src in DERIV_EXPRS {
            let t = tape(src);
            let (f, g, h) = hess3(&t, p);
            let (f1, g1) = grad3(&t, p);
            prop_assert!(close(f, f1, 1e-12) && close(f, f3(&t, p), 1e-12), "{}", src);
            for i in 0..3 {
                prop_assert!(close(g[i], g1[i], 1e-12), "{}: gradients differ", src);
                for j in 0..3 {
                    prop_assert!(h[i][j] == h[j][i] || close(h[i][j], h[j][i], 1e-12));
                    let e = 1e-4;
                    let fd = (f3(&t, shifted(p, i, e, j, e)) - f3(&t, shifted(p, i, e, j, -e))
                        - f3(&t, shifted(p, i, -e, j, e)) + f3(&t, shifted(p, i, -e, j, -e)))
                        / (4.0 * e * e);
                    prop_assert!(close(h[i][j], fd, 1e-4), "{}: H[{}][{}] = {} but FD {}", src, i, j, h[i][j], fd);
                }
            }
        }
    }

    #[test]
    fn structure_is_a_superset_of_the_numerical_pattern(x in unit(), y in unit(), z in unit()) {
        prop_assume!(kink_free(x, y, z));
        for src in DERIV_EXPRS {
            let t = tape(src);
            let (_, g, h) = hess3(&t, [x, y, z]);
            for i in 0..3 {
                if g[i] != 0.0 {
                    prop_assert!(t.inputs().contains(&i), "{}: d/dx{} = {} not in {:?}", src, i, g[i], t.inputs());
                }
                for j in 0..=i {
                    if h[i][j].abs() > 1e-12 {
                        prop_assert!(t.hessian_pairs().contains(&(i, j)),
                            "{}: H[{}][{}] = {} not in {:?}", src, i, j, h[i][j], t.hessian_pairs());
                    }
                }
            }
        }
    }
}

#[test]
fn patterns_are_not_naive() {
    // at least the structure is tighter than "all pairs of inputs" for these
    for src in ["x*y + z", "x*(y+z)", "x*y + y*z", "abs(x*y) + z"] {
        let t = tape(src);
        let n = t.inputs().len();
        assert!(t.hessian_pairs().len() < n * (n + 1) / 2, "{src}");
    }
}

#[test]
fn eval_generic_over_dual_types() {
    // HyperDual: mixed second derivative of x*y*z wrt x, y = z
    use num_dual::HyperDual64;
    let t = tape("x*y*z + sin(x)");
    let mut inputs = vec![
        HyperDual64::from_re(X),
        HyperDual64::from_re(Y),
        HyperDual64::from_re(Z),
    ];
    inputs[0].eps1 = 1.0;
    inputs[1].eps2 = 1.0;
    let v = t.eval(&inputs, &mut Vec::new());
    assert_close!(v.re, X * Y * Z + X.sin());
    assert_close!(v.eps1, Y * Z + X.cos());
    assert_close!(v.eps2, X * Z);
    assert_close!(v.eps1eps2, Z);
}

#[test]
fn tanh_and_its_derivatives_stay_finite_far_from_zero() {
    use num_dual::{Dual2_64, HyperDual64};
    // a smoothed step ½ (1 + tanh(x/δ)) evaluated 1e4 widths from its switch: num-dual's own
    // tanh (sinh/cosh) is NaN there
    let t = tape("0.5 + 0.5*tanh(x/0.001)");
    for x in [-20.0, -1.0, -1e-3, 0.0, 2e-4, 1.0, 20.0] {
        let d = t.eval(&[Dual2_64::from_re(x).derivative()], &mut Vec::new());
        let th = (x / 0.001f64).tanh();
        let (v, d1, d2) = (
            0.5 + 0.5 * th,
            0.5 * (1.0 - th * th) / 0.001,
            -(1.0 - th * th) * th / 1e-6,
        );
        assert!(close(d.re, v, 1e-14), "x = {x}: value {} vs {v}", d.re);
        assert!(close(d.v1, d1, 1e-12), "x = {x}: slope {} vs {d1}", d.v1);
        assert!(
            close(d.v2, d2, 1e-10),
            "x = {x}: curvature {} vs {d2}",
            d.v2
        );
        let h = t.eval(&[HyperDual64::new(x, 1.0, 1.0, 0.0)], &mut Vec::new());
        assert!(
            close(h.eps1eps2, d2, 1e-10),
            "x = {x}: {} vs {d2}",
            h.eps1eps2
        );
    }
}

#[test]
fn affine_form_reproduces_affine_tapes_and_refuses_the_rest() {
    // affine by their ops: the form evaluates to the tape's value at scattered points
    for src in [
        "x",
        "2*x - y/4 + 3",
        "-(x - 2*w) + c*z",
        "x + x - 3*x",
        "(x + 1)/2 - g",
        "interp1(lin, v, x)",
    ] {
        let t = tape(src);
        let (c0, terms) = t.affine_form().unwrap_or_else(|| panic!("{src} is affine"));
        for k in 0..5 {
            let p: Vec<f64> = (0..8)
                .map(|i| ((i * 7 + k * 3) % 11) as f64 * 0.37 - 1.5)
                .collect();
            let form = c0 + terms.iter().map(|&(s, c)| c * p[s]).sum::<f64>();
            assert!((form - t.eval_f64(&p)).abs() < 1e-12, "{src}: {form}");
        }
        assert!(
            terms.windows(2).all(|w| w[0].0 < w[1].0),
            "{src}: sorted, unique"
        );
    }
    // x + x − 3x cancels to −x: one term
    assert_eq!(
        tape("x + x - 3*x").affine_form(),
        Some((0.0, vec![(0, -1.0)]))
    );
    // piecewise linear or nonlinear: never folded, whatever their Hessian pattern says
    for src in [
        "abs(x)",
        "min(x, y)",
        "max(x, 2)",
        "x*y",
        "sin(x)",
        "x^2",
        "1/x",
    ] {
        assert_eq!(tape(src).affine_form(), None, "{src}");
    }
}

/// Issue 21 item 5: a speed √(x² + y² + z²) at rest has finite derivatives (the least-norm
/// subgradient 0), where 0·∞ gave NaN; away from 0 √ is untouched.
#[test]
fn sqrt_at_zero_has_zero_derivatives_instead_of_nan() {
    let t = tape("sqrt(x^2 + y^2 + z^2)");
    let (f, g, h) = hess3(&t, [0.0, 0.0, 0.0]);
    assert_eq!(f, 0.0);
    assert!(g.iter().all(|&v| v == 0.0), "{g:?}");
    assert!(h.iter().flatten().all(|&v| v == 0.0), "{h:?}");
    // at a point, the exact gradient x/|x| and Hessian (I − x̂x̂ᵀ)/|x|
    let p: [f64; 3] = [0.3, -0.4, 1.2];
    let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    let (f, g, h) = hess3(&t, p);
    assert!(close(f, n, 1e-15));
    for i in 0..3 {
        assert!(close(g[i], p[i] / n, 1e-14), "{g:?}");
        for j in 0..3 {
            let delta = if i == j { 1.0 } else { 0.0 };
            assert!(close(h[i][j], (delta - p[i] * p[j] / (n * n)) / n, 1e-13));
        }
    }
    // plain √x at 0 too: finite, 0
    let (_, g, _) = hess3(&tape("sqrt(x) + y"), [0.0, 2.0, 0.0]);
    assert_eq!(g, [0.0, 1.0, 0.0]);
}

/// A polynomial of degree 3 in each variable: a not-a-knot tensor spline reproduces it.
fn bicubic(x: f64, y: f64) -> f64 {
    1.0 + 0.5 * x - x * x * y + 0.25 * x.powi(3) * y.powi(2) - 0.3 * y.powi(3) + x * y.powi(3)
}

/// Issue 21 item 7: `interp2(table, column, x, y)` is the bicubic not-a-knot spline over the
/// grid of the table's first two columns (rows in any order): exact on a bicubic polynomial,
/// with exact first and second derivatives, linear outside, and clear errors.
#[test]
fn interp2_reproduces_a_bicubic_with_its_derivatives() {
    let t = tape("interp2(grid, z, x, y)");
    let f = |v: [f64; 3]| bicubic(v[0], v[1]);
    for p in [
        [0.7, 0.2, 0.0],
        [2.1, 1.7, 0.0],
        [0.0, -1.0, 0.0],
        [1.5, 0.5, 0.0],
    ] {
        let (v, g, h) = hess3(&t, p);
        assert!(close(v, f(p), 1e-12), "{p:?}: {v} vs {}", f(p));
        let (x, y) = (p[0], p[1]);
        let gx = 0.5 - 2.0 * x * y + 0.75 * x * x * y * y + y.powi(3);
        let gy = -x * x + 0.5 * x.powi(3) * y - 0.9 * y * y + 3.0 * x * y * y;
        assert!(
            close(g[0], gx, 1e-11) && close(g[1], gy, 1e-11),
            "{p:?}: {g:?}"
        );
        assert_eq!(g[2], 0.0);
        let hxy = -2.0 * x + 1.5 * x * x * y + 3.0 * y * y;
        assert!(
            close(h[0][1], hxy, 1e-10) && close(h[1][0], hxy, 1e-10),
            "{h:?}"
        );
        let hxx = -2.0 * y + 1.5 * x * y * y;
        let hyy = 0.5 * x.powi(3) - 1.8 * y + 6.0 * x * y;
        assert!(
            close(h[0][0], hxx, 1e-10) && close(h[1][1], hyy, 1e-10),
            "{h:?}"
        );
    }
    // outside the grid: linear in x along the edge (second derivative 0)
    let (_, _, h) = hess3(&t, [3.5, 0.2, 0.0]);
    assert!(h[0][0].abs() < 1e-12, "{h:?}");
    // constants fold, and a missing grid point is an error naming the table
    assert!(close(
        ev("interp2(grid, z, 0.4, 0.5)"),
        bicubic(0.4, 0.5),
        1e-12
    ));
    let e = compile_err("interp2(grid, holes, x, y)");
    assert!(e.to_string().contains("full grid"), "{e}");
    let e = compile_err("interp2(grid, nope, x, y)");
    assert!(e.to_string().contains("unknown table column 'nope'"), "{e}");
}
