//! The expression parser and compiler, and evaluation of the compiled tape on f64 and on
//! second-order duals. Line 1 is the expression; lines 2.. define auxiliary names `a0`, `a1`, ...
//! it may use (inlined by the compiler). Inputs are `x`, `y`, `u`; `c` is a constant; `tab` is a
//! table with columns `x` and `f`.
#![no_main]
use libfuzzer_sys::fuzz_target;
use num_dual::Dual2_64;
use ocp::expr::{compile, parse, Ast, Resolved, Resolver};

struct R {
    aux: Vec<Option<Ast>>,
}

impl Resolver for R {
    fn ident(&self, name: &str) -> Option<Resolved<'_>> {
        match name {
            "x" => Some(Resolved::Input(0)),
            "y" => Some(Resolved::Input(1)),
            "u" => Some(Resolved::Input(2)),
            "c" => Some(Resolved::Constant(2.5)),
            _ => {
                let k: usize = name.strip_prefix('a')?.parse().ok()?;
                let ast = self.aux.get(k)?.as_ref()?;
                Some(Resolved::Inline {
                    name: name.to_string(),
                    ast,
                })
            }
        }
    }
    fn table(&self, table: &str, column: &str) -> Option<(Vec<f64>, Vec<f64>)> {
        (table == "tab" && column == "f")
            .then(|| (vec![0.0, 1.0, 2.0, 4.0], vec![1.0, -1.0, 3.0, 0.5]))
    }
}

fuzz_target!(|data: &[u8]| {
    let Ok(src) = std::str::from_utf8(data) else {
        return;
    };
    let mut lines = src.split('\n');
    let main = lines.next().unwrap_or("");
    let aux = lines.take(8).map(|l| parse(l).ok()).collect();
    let r = R { aux };
    let Ok(ast) = parse(main) else {
        return;
    };
    let Ok(tape) = compile(&ast, &r) else {
        return;
    };
    let inputs = [0.3, -1.7, 2.0];
    let v = tape.eval_f64(&inputs);
    let _ = v;
    let mut ws = Vec::new();
    for k in 0..3 {
        let d: Vec<Dual2_64> = (0..3)
            .map(|i| {
                let v = Dual2_64::from_re(inputs[i]);
                if i == k {
                    v.derivative()
                } else {
                    v
                }
            })
            .collect();
        let _ = tape.eval(&d, &mut ws);
    }
});
