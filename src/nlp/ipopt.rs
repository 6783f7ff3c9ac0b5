//! The unsafe part: Ipopt's C interface (`ipopt-sys` CNLP) behind a safe `solve`.
//!
//! Every trampoline runs its body inside `catch_unwind`; a panic is recorded, reported to Ipopt
//! as a failed evaluation, and the next intermediate callback stops the solve, so that the
//! panic becomes an [`NlpError::CallbackPanicked`] and never crosses the C boundary.

use super::options::OptValue;
use super::{
    EvalResult, IpoptOptions, IterInfo, Nlp, NlpError, Observer, SolveResult, Status, Timing,
};
use ipopt_sys as sys;
use std::ffi::CString;
use std::os::raw::{c_int, c_void};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

static INTERRUPT: AtomicBool = AtomicBool::new(false);

/// Debian's sequential MUMPS is not thread-safe: two Ipopt solves in threads of one process
/// end in `MPI_ABORT` (seen in this crate's own test suite). Every solve holds this lock; run
/// parallel work in separate processes.
static SOLVE_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The process-wide interrupt flag. Setting it (e.g. from a Ctrl-C handler) makes every running
/// solve stop at its next iteration with [`Status::Interrupted`] and return its last iterate.
/// [`Ipopt::solve`] does not clear it; callers that want to solve again clear it themselves.
pub fn interrupt_flag() -> &'static AtomicBool {
    &INTERRUPT
}

/// The Ipopt solver with its options and observers.
pub struct Ipopt<'a> {
    options: IpoptOptions,
    observers: Vec<Observer<'a>>,
}

struct UserData<'p, 'o> {
    nlp: &'p mut dyn Nlp,
    n: usize,
    m: usize,
    observers: &'p mut [Observer<'o>],
    callback_time: Duration,
    eval_failures: usize,
    first_failure: Option<String>,
    last_failure: Option<String>,
    panic: Option<(&'static str, String)>,
    stop: Option<Status>,
    iterations: usize,
    history: Vec<IterInfo>,
    start: Instant,
    max_wall_time: Option<f64>,
    exact_hessian: bool,
}

fn panic_message(p: Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic payload".to_string()
    }
}

/// Runs `f` on the user data with timing and panic protection; returns Ipopt's bool.
unsafe fn guarded(
    ud: *mut c_void,
    name: &'static str,
    f: impl FnOnce(&mut UserData) -> bool,
) -> sys::CNLP_Bool {
    // SAFETY: `ud` is the `&mut UserData` passed to `cnlp_solve`, alive for the whole solve, and
    // Ipopt calls back on the solving thread only.
    let data = &mut *(ud as *mut UserData);
    if data.panic.is_some() {
        return 0;
    }
    let t = Instant::now();
    let r = catch_unwind(AssertUnwindSafe(|| f(&mut *data)));
    data.callback_time += t.elapsed();
    match r {
        Ok(true) => 1,
        Ok(false) => {
            data.eval_failures += 1;
            0
        }
        Err(p) => {
            data.panic = Some((name, panic_message(p)));
            0
        }
    }
}

impl UserData<'_, '_> {
    /// Notes why an evaluation failed (the count is kept by [`guarded`]); returns `false`.
    fn failed(&mut self, callback: &str, why: String) -> bool {
        let m = format!("{callback}: {why}");
        if self.first_failure.is_none() {
            self.first_failure = Some(m.clone());
        }
        self.last_failure = Some(m);
        false
    }

    /// `r` of an evaluation that filled `v`: true when it succeeded with finite values.
    fn check(&mut self, callback: &str, r: EvalResult, v: &[f64]) -> bool {
        match r {
            Err(e) => self.failed(callback, e.0),
            Ok(()) => match v.iter().position(|x| !x.is_finite()) {
                Some(i) => self.failed(callback, format!("entry {i} is {}", v[i])),
                None => true,
            },
        }
    }
}

unsafe fn slice<'a>(p: *const f64, n: usize) -> &'a [f64] {
    if n == 0 || p.is_null() {
        &[]
    } else {
        std::slice::from_raw_parts(p, n)
    }
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> &'a mut [T] {
    if n == 0 || p.is_null() {
        &mut []
    } else {
        std::slice::from_raw_parts_mut(p, n)
    }
}

unsafe extern "C" fn cb_sizes(
    n: *mut sys::CNLP_Index,
    m: *mut sys::CNLP_Index,
    nnz_jac: *mut sys::CNLP_Index,
    nnz_h: *mut sys::CNLP_Index,
    ud: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    guarded(ud, "sizes", |d| {
        *n = d.n as c_int;
        *m = d.m as c_int;
        *nnz_jac = d.nlp.jacobian_nonzeros() as c_int;
        *nnz_h = if d.exact_hessian {
            d.nlp.hessian_nonzeros() as c_int
        } else {
            0
        };
        true
    })
}

unsafe extern "C" fn cb_init(
    n: sys::CNLP_Index,
    init_x: sys::CNLP_Bool,
    x: *mut sys::CNLP_Number,
    init_z: sys::CNLP_Bool,
    z_l: *mut sys::CNLP_Number,
    z_u: *mut sys::CNLP_Number,
    m: sys::CNLP_Index,
    init_lambda: sys::CNLP_Bool,
    lambda: *mut sys::CNLP_Number,
    ud: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    guarded(ud, "initial point", |d| {
        let (n, m) = (n as usize, m as usize);
        if init_x != 0 {
            d.nlp.initial_point(slice_mut(x, n));
        }
        if init_z != 0 || init_lambda != 0 {
            let mut lam = vec![0.0; m];
            let mut zl = vec![0.0; n];
            let mut zu = vec![0.0; n];
            let have = d.nlp.initial_multipliers(&mut lam, &mut zl, &mut zu);
            if init_lambda != 0 {
                slice_mut(lambda, m).copy_from_slice(&lam);
            }
            if init_z != 0 {
                slice_mut(z_l, n).copy_from_slice(&zl);
                slice_mut(z_u, n).copy_from_slice(&zu);
            }
            return have || (init_z == 0 && init_lambda == 0);
        }
        true
    })
}

unsafe extern "C" fn cb_bounds(
    n: sys::CNLP_Index,
    x_l: *mut sys::CNLP_Number,
    x_u: *mut sys::CNLP_Number,
    m: sys::CNLP_Index,
    g_l: *mut sys::CNLP_Number,
    g_u: *mut sys::CNLP_Number,
    ud: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    guarded(ud, "bounds", |d| {
        let (xl, xu) = (slice_mut(x_l, n as usize), slice_mut(x_u, n as usize));
        d.nlp.variable_bounds(xl, xu);
        let (gl, gu) = (slice_mut(g_l, m as usize), slice_mut(g_u, m as usize));
        d.nlp.constraint_bounds(gl, gu);
        // Ipopt's convention for "no bound" is ±1e19 (nlp_lower/upper_bound_inf).
        for v in xl.iter_mut().chain(gl.iter_mut()) {
            if *v == f64::NEG_INFINITY {
                *v = -1e20;
            }
        }
        for v in xu.iter_mut().chain(gu.iter_mut()) {
            if *v == f64::INFINITY {
                *v = 1e20;
            }
        }
        true
    })
}

unsafe extern "C" fn cb_eval_f(
    n: sys::CNLP_Index,
    x: *const sys::CNLP_Number,
    new_x: sys::CNLP_Bool,
    obj: *mut sys::CNLP_Number,
    ud: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    guarded(ud, "objective", |d| {
        match d.nlp.objective(slice(x, n as usize), new_x != 0) {
            Ok(f) if f.is_finite() => {
                *obj = f;
                true
            }
            Ok(f) => d.failed("objective", format!("the objective is {f}")),
            Err(e) => d.failed("objective", e.0),
        }
    })
}

unsafe extern "C" fn cb_eval_grad_f(
    n: sys::CNLP_Index,
    x: *const sys::CNLP_Number,
    new_x: sys::CNLP_Bool,
    grad: *mut sys::CNLP_Number,
    ud: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    guarded(ud, "gradient", |d| {
        let g = slice_mut(grad, n as usize);
        let r = d.nlp.gradient(slice(x, n as usize), new_x != 0, g);
        d.check("gradient", r, g)
    })
}

unsafe extern "C" fn cb_eval_g(
    n: sys::CNLP_Index,
    x: *const sys::CNLP_Number,
    new_x: sys::CNLP_Bool,
    m: sys::CNLP_Index,
    g: *mut sys::CNLP_Number,
    ud: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    guarded(ud, "constraints", |d| {
        let g = slice_mut(g, m as usize);
        let r = d.nlp.constraints(slice(x, n as usize), new_x != 0, g);
        d.check("constraints", r, g)
    })
}

unsafe extern "C" fn cb_eval_jac_g(
    n: sys::CNLP_Index,
    x: *const sys::CNLP_Number,
    new_x: sys::CNLP_Bool,
    _m: sys::CNLP_Index,
    nele: sys::CNLP_Index,
    irow: *mut sys::CNLP_Index,
    jcol: *mut sys::CNLP_Index,
    values: *mut sys::CNLP_Number,
    ud: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    guarded(ud, "jacobian", |d| {
        let nele = nele as usize;
        if values.is_null() {
            let mut r = vec![0usize; nele];
            let mut c = vec![0usize; nele];
            d.nlp.jacobian_structure(&mut r, &mut c);
            let (ir, jc) = (slice_mut(irow, nele), slice_mut(jcol, nele));
            for k in 0..nele {
                ir[k] = r[k] as c_int;
                jc[k] = c[k] as c_int;
            }
            true
        } else {
            let v = slice_mut(values, nele);
            let r = d.nlp.jacobian_values(slice(x, n as usize), new_x != 0, v);
            d.check("jacobian", r, v)
        }
    })
}

unsafe extern "C" fn cb_eval_h(
    n: sys::CNLP_Index,
    x: *const sys::CNLP_Number,
    new_x: sys::CNLP_Bool,
    obj_factor: sys::CNLP_Number,
    m: sys::CNLP_Index,
    lambda: *const sys::CNLP_Number,
    _new_lambda: sys::CNLP_Bool,
    nele: sys::CNLP_Index,
    irow: *mut sys::CNLP_Index,
    jcol: *mut sys::CNLP_Index,
    values: *mut sys::CNLP_Number,
    ud: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    guarded(ud, "hessian", |d| {
        let nele = nele as usize;
        if values.is_null() {
            let mut r = vec![0usize; nele];
            let mut c = vec![0usize; nele];
            d.nlp.hessian_structure(&mut r, &mut c);
            let (ir, jc) = (slice_mut(irow, nele), slice_mut(jcol, nele));
            for k in 0..nele {
                ir[k] = r[k] as c_int;
                jc[k] = c[k] as c_int;
            }
            true
        } else {
            let v = slice_mut(values, nele);
            let lam = slice(lambda, m as usize);
            let r = d
                .nlp
                .hessian_values(slice(x, n as usize), new_x != 0, obj_factor, lam, v);
            d.check("hessian", r, v)
        }
    })
}

unsafe extern "C" fn cb_scaling(
    obj_scaling: *mut sys::CNLP_Number,
    use_x_scaling: *mut sys::CNLP_Bool,
    n: sys::CNLP_Index,
    x_scaling: *mut sys::CNLP_Number,
    use_g_scaling: *mut sys::CNLP_Bool,
    m: sys::CNLP_Index,
    g_scaling: *mut sys::CNLP_Number,
    ud: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    guarded(ud, "scaling", |d| {
        let xs = slice_mut(x_scaling, n as usize);
        let gs = slice_mut(g_scaling, m as usize);
        xs.fill(1.0);
        gs.fill(1.0);
        *obj_scaling = 1.0;
        let have = d.nlp.scaling(&mut *obj_scaling, xs, gs);
        let ok = have
            && obj_scaling
                .as_ref()
                .is_some_and(|v| v.is_finite() && *v > 0.0)
            && xs
                .iter()
                .chain(gs.iter())
                .all(|v| v.is_finite() && *v > 0.0);
        *use_x_scaling = c_int::from(ok);
        *use_g_scaling = c_int::from(ok);
        if !ok {
            *obj_scaling = 1.0;
        }
        true
    })
}

#[allow(clippy::too_many_arguments)]
unsafe extern "C" fn cb_intermediate(
    alg_mod: sys::CNLP_AlgorithmMode,
    iter_count: sys::CNLP_Index,
    obj_value: sys::CNLP_Number,
    inf_pr: sys::CNLP_Number,
    inf_du: sys::CNLP_Number,
    mu: sys::CNLP_Number,
    _d_norm: sys::CNLP_Number,
    _regularization_size: sys::CNLP_Number,
    _alpha_du: sys::CNLP_Number,
    alpha_pr: sys::CNLP_Number,
    _ls_trials: sys::CNLP_Index,
    ud: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    // SAFETY: as in `guarded`.
    let data = &mut *(ud as *mut UserData);
    if data.panic.is_some() {
        return 0;
    }
    let info = IterInfo {
        iteration: iter_count.max(0) as usize,
        objective: obj_value,
        inf_pr,
        inf_du,
        mu,
        alpha_pr,
        restoration: alg_mod == sys::CNLP_AlgorithmMode_CNLP_RESTORATION_PHASE_MODE,
    };
    data.iterations = info.iteration;
    data.history.push(info);
    if INTERRUPT.load(Ordering::Relaxed) {
        data.stop = Some(Status::Interrupted);
        return 0;
    }
    if let Some(limit) = data.max_wall_time {
        if data.start.elapsed().as_secs_f64() > limit {
            data.stop = Some(Status::WallTimeExceeded);
            return 0;
        }
    }
    let mut go_on = true;
    let observers = &mut *data.observers;
    let r = catch_unwind(AssertUnwindSafe(|| {
        for o in observers.iter_mut() {
            go_on &= o(&info);
        }
    }));
    if let Err(p) = r {
        data.panic = Some(("observer", panic_message(p)));
        return 0;
    }
    if !go_on {
        data.stop = Some(Status::UserRequestedStop);
        return 0;
    }
    1
}

fn status_from_code(code: sys::CNLP_ApplicationReturnStatus) -> Status {
    match code {
        sys::CNLP_ApplicationReturnStatus_CNLP_SOLVE_SUCCEEDED => Status::Solved,
        sys::CNLP_ApplicationReturnStatus_CNLP_SOLVED_TO_ACCEPTABLE_LEVEL => {
            Status::SolvedToAcceptableLevel
        }
        sys::CNLP_ApplicationReturnStatus_CNLP_INFEASIBLE_PROBLEM_DETECTED => Status::Infeasible,
        sys::CNLP_ApplicationReturnStatus_CNLP_SEARCH_DIRECTION_BECOMES_TOO_SMALL => {
            Status::SearchDirectionTooSmall
        }
        sys::CNLP_ApplicationReturnStatus_CNLP_DIVERGING_ITERATES => Status::DivergingIterates,
        sys::CNLP_ApplicationReturnStatus_CNLP_USER_REQUESTED_STOP => Status::UserRequestedStop,
        sys::CNLP_ApplicationReturnStatus_CNLP_FEASIBLE_POINT_FOUND => Status::FeasiblePointFound,
        sys::CNLP_ApplicationReturnStatus_CNLP_MAXIMUM_ITERATIONS_EXCEEDED => Status::MaxIterations,
        sys::CNLP_ApplicationReturnStatus_CNLP_RESTORATION_FAILED => Status::RestorationFailed,
        sys::CNLP_ApplicationReturnStatus_CNLP_ERROR_IN_STEP_COMPUTATION => {
            Status::ErrorInStepComputation
        }
        sys::CNLP_ApplicationReturnStatus_CNLP_MAXIMUM_CPUTIME_EXCEEDED => Status::MaxCpuTime,
        sys::CNLP_ApplicationReturnStatus_CNLP_NOT_ENOUGH_DEGREES_OF_FREEDOM => {
            Status::NotEnoughDegreesOfFreedom
        }
        sys::CNLP_ApplicationReturnStatus_CNLP_INVALID_PROBLEM_DEFINITION => {
            Status::InvalidProblemDefinition
        }
        sys::CNLP_ApplicationReturnStatus_CNLP_INVALID_OPTION => Status::InvalidOption,
        sys::CNLP_ApplicationReturnStatus_CNLP_INVALID_NUMBER_DETECTED => {
            Status::InvalidNumberDetected
        }
        sys::CNLP_ApplicationReturnStatus_CNLP_UNRECOVERABLE_EXCEPTION => {
            Status::UnrecoverableException
        }
        sys::CNLP_ApplicationReturnStatus_CNLP_NONIPOPT_EXCEPTION_THROWN => {
            Status::NonIpoptException
        }
        sys::CNLP_ApplicationReturnStatus_CNLP_INSUFFICIENT_MEMORY => Status::InsufficientMemory,
        sys::CNLP_ApplicationReturnStatus_CNLP_INTERNAL_ERROR => Status::InternalError,
        #[allow(clippy::unnecessary_cast)] // the C enum's Rust type differs across platforms
        other => Status::Unknown(other as i32),
    }
}

struct ProblemHandle(sys::CNLP_ProblemPtr);

impl Drop for ProblemHandle {
    fn drop(&mut self) {
        // SAFETY: created by cnlp_create_problem and freed once.
        unsafe { sys::cnlp_free_problem(self.0) }
    }
}

impl<'a> Ipopt<'a> {
    /// A solver with these options.
    pub fn new(options: IpoptOptions) -> Ipopt<'a> {
        Ipopt {
            options,
            observers: Vec::new(),
        }
    }

    /// The options.
    pub fn options(&self) -> &IpoptOptions {
        &self.options
    }

    /// Adds an observer called once per iteration; it returns `false` to stop the solve.
    pub fn add_observer(&mut self, o: impl FnMut(&IterInfo) -> bool + 'a) {
        self.observers.push(Box::new(o));
    }

    /// Solves `nlp`. Non-convergence is reported in [`SolveResult::status`]; `Err` means setup
    /// failed or a callback panicked.
    pub fn solve(&mut self, nlp: &mut dyn Nlp) -> Result<SolveResult, NlpError> {
        self.options.validate()?;
        // A poisoned lock only means an earlier solve panicked outside Ipopt; the lock guards no data.
        let _guard = SOLVE_LOCK.lock().unwrap_or_else(|e| e.into_inner());
        let n = nlp.num_variables();
        let m = nlp.num_constraints();
        if n == 0 {
            return Err(NlpError::Inconsistent("the NLP has no variables".into()));
        }
        if n > i32::MAX as usize || m > i32::MAX as usize {
            return Err(NlpError::Inconsistent(
                "the NLP is too large for Ipopt".into(),
            ));
        }
        let exact_hessian = self.options.hessian == super::HessianMode::Exact && nlp.has_hessian();
        let mut raw: sys::CNLP_ProblemPtr = std::ptr::null_mut();
        // SAFETY: all callbacks are valid `extern "C"` functions with the CNLP signatures.
        let status = unsafe {
            sys::cnlp_create_problem(
                &mut raw,
                0,
                Some(cb_sizes),
                Some(cb_init),
                Some(cb_bounds),
                Some(cb_eval_f),
                Some(cb_eval_g),
                Some(cb_eval_grad_f),
                Some(cb_eval_jac_g),
                Some(cb_eval_h),
                Some(cb_scaling),
            )
        };
        if status != sys::CNLP_CreateProblemStatus_CNLP_SUCCESS || raw.is_null() {
            return Err(NlpError::Create(format!("status {status}")));
        }
        let handle = ProblemHandle(raw);
        let mut opts = self.options.to_ipopt();
        if self.options.scaling == super::ScalingMethod::User {
            let mut o = 1.0;
            let mut xs = vec![1.0; n];
            let mut gs = vec![1.0; m];
            if !nlp.scaling(&mut o, &mut xs, &mut gs) {
                opts.retain(|(k, _)| *k != "nlp_scaling_method");
                opts.push(("nlp_scaling_method", OptValue::Str("gradient-based".into())));
            }
        }
        if !exact_hessian {
            opts.retain(|(k, _)| *k != "hessian_approximation");
            opts.push((
                "hessian_approximation",
                OptValue::Str("limited-memory".into()),
            ));
        }
        for (key, value) in &opts {
            let k = CString::new(*key).expect("option keys have no NUL");
            // SAFETY: valid problem pointer and NUL-terminated strings.
            let ok = unsafe {
                match value {
                    OptValue::Num(v) => sys::cnlp_add_num_option(handle.0, k.as_ptr(), *v),
                    OptValue::Int(v) => sys::cnlp_add_int_option(handle.0, k.as_ptr(), *v),
                    OptValue::Str(s) => {
                        let v = CString::new(s.as_str())
                            .map_err(|_| NlpError::InvalidOption(format!("{key} has a NUL")))?;
                        sys::cnlp_add_str_option(handle.0, k.as_ptr(), v.as_ptr())
                    }
                }
            };
            if ok == 0 {
                return Err(NlpError::OptionRejected {
                    name: key.to_string(),
                    value: format!("{value:?}"),
                });
            }
        }
        if let Some(path) = &self.options.output_file {
            let p = CString::new(path.to_string_lossy().as_bytes())
                .map_err(|_| NlpError::InvalidOption("output_file has a NUL".into()))?;
            // SAFETY: valid pointer and string.
            let ok = unsafe {
                sys::cnlp_open_output_file(handle.0, p.as_ptr(), self.options.file_print_level)
            };
            if ok == 0 {
                return Err(NlpError::InvalidOption(format!(
                    "cannot open Ipopt output file {}",
                    path.display()
                )));
            }
        }
        // SAFETY: valid problem pointer and callback.
        unsafe { sys::cnlp_set_intermediate_callback(handle.0, Some(cb_intermediate)) };

        let start = Instant::now();
        let mut data = UserData {
            nlp,
            n,
            m,
            observers: &mut self.observers,
            callback_time: Duration::ZERO,
            eval_failures: 0,
            first_failure: None,
            last_failure: None,
            panic: None,
            stop: None,
            iterations: 0,
            history: Vec::new(),
            start,
            max_wall_time: self.options.max_wall_time,
            exact_hessian,
        };
        // SAFETY: `data` outlives the call; Ipopt passes the pointer back to our callbacks only.
        let res = unsafe { sys::cnlp_solve(handle.0, &mut data as *mut UserData as *mut c_void) };
        let total = start.elapsed();
        if let Some((callback, message)) = data.panic.take() {
            return Err(NlpError::CallbackPanicked { callback, message });
        }
        let mut status = status_from_code(res.status);
        if status == Status::UserRequestedStop {
            if let Some(s) = data.stop {
                status = s;
            }
        }
        // SAFETY: Ipopt owns these arrays until the problem is freed; sizes are n and m. They
        // may be null if Ipopt failed before allocating them.
        let copy = |p: *const f64, len: usize| unsafe { slice(p, len).to_vec() };
        let pad = |mut v: Vec<f64>, len: usize| {
            v.resize(len, f64::NAN);
            v
        };
        let x = pad(copy(res.data.x, n), n);
        let lambda = pad(copy(res.data.mult_g, m), m);
        let z_l = pad(copy(res.data.mult_x_L, n), n);
        let z_u = pad(copy(res.data.mult_x_U, n), n);
        let g = pad(copy(res.g, m), m);
        let result = SolveResult {
            status,
            x,
            lambda,
            z_l,
            z_u,
            g,
            objective: res.obj_val,
            iterations: data.iterations,
            eval_failures: data.eval_failures,
            first_eval_failure: data.first_failure.take(),
            last_eval_failure: data.last_failure.take(),
            history: std::mem::take(&mut data.history),
            timing: Timing::from_durations(data.callback_time, total),
        };
        drop(handle);
        Ok(result)
    }
}
