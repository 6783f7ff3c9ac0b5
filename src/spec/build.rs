//! Building a problem in Rust, without a YAML file.
//!
//! The builder fills the same typed structs that a problem file is read into ([`ProblemSpec`],
//! [`PhaseSpec`], ...), so a problem built in Rust goes through exactly the checks and the
//! resolution of a file (`problem::resolve`), and its errors name the field the same way:
//! `<rust:squat>:1:5: phases[0].dynamics.x: unknown variable ...`. [`ProblemBuilder::build`] gives the
//! [`SpecFile`] that `problem::resolve` and the driver take.
//!
//! ```no_run
//! use ocp::spec::build::{ProblemBuilder, PhaseBuilder};
//! use ocp::spec::{CostKind, StateSpec};
//! let file = ProblemBuilder::new("brachistochrone")
//!     .constant("g", 9.8)
//!     .phase(
//!         PhaseBuilder::new("p1", 0.0, (0.0, 10.0))
//!             .state(StateSpec::named("x").range(0.0, 20.0).initial(0.0).final_value(2.0))
//!             .state(StateSpec::named("y").range(0.0, 20.0).initial(0.0).final_value(2.0))
//!             .state(StateSpec::named("v").range(0.0, 20.0).initial(0.0))
//!             .control("theta", 0.0, 6.3)
//!             .dynamics("x", "v*sin(theta)")
//!             .dynamics("y", "v*cos(theta)")
//!             .dynamics("v", "g*cos(theta)"),
//!     )
//!     .minimize("tf")
//!     .build();
//! ```

use super::{
    Bounds, ControlSpec, CostKind, CostSpec, EventSpec, GuessSpec, LinkageSpec, Locator, MeshSpec,
    ModelDynamicsSpec, ModelUseSpec, ObjectiveSpec, ParameterSpec, PathSpec, PhaseSpec,
    ProblemSpec, SchemeSpec, SolverSpec, SpecFile, StateSpec,
};
use std::path::{Path, PathBuf};

impl From<f64> for Bounds {
    /// A fixed value.
    fn from(v: f64) -> Bounds {
        Bounds::fixed(v)
    }
}

impl From<(f64, f64)> for Bounds {
    /// `(lower, upper)`.
    fn from((lower, upper): (f64, f64)) -> Bounds {
        Bounds {
            lower: Some(lower),
            upper: Some(upper),
            guess: None,
        }
    }
}

impl StateSpec {
    /// A state with no bounds of its own (in a model phase: the model's).
    pub fn named(name: &str) -> StateSpec {
        StateSpec {
            name: name.into(),
            unit: None,
            lower: None,
            upper: None,
            initial: Bounds::default(),
            final_: Bounds::default(),
            guess: None,
        }
    }
    /// Bounds over the whole phase.
    pub fn range(mut self, lower: f64, upper: f64) -> StateSpec {
        self.lower = Some(lower);
        self.upper = Some(upper);
        self
    }
    /// Bounds at the phase start: a number fixes it, `(lower, upper)` bounds it.
    pub fn initial(mut self, b: impl Into<Bounds>) -> StateSpec {
        self.initial = b.into();
        self
    }
    /// Bounds at the phase end.
    pub fn final_value(mut self, b: impl Into<Bounds>) -> StateSpec {
        self.final_ = b.into();
        self
    }
    /// A constant guess.
    pub fn guess(mut self, g: f64) -> StateSpec {
        self.guess = Some(GuessSpec::Constant(g));
        self
    }
}

impl ModelUseSpec {
    /// A model file (relative to the problem's directory) with every setting at its default.
    pub fn file(path: impl Into<PathBuf>) -> ModelUseSpec {
        ModelUseSpec {
            file: path.into(),
            mass_scale: None,
            activation: None,
            dynamics: ModelDynamicsSpec::default(),
            activation_dynamics: None,
            reserve: None,
            passive_muscle_forces: None,
            body_mass_kg: None,
            gh_stability: None,
            max_isometric_force_scale: None,
            active_force_width_scale: None,
            fiber_damping: None,
            wrapping: None,
            lock: None,
            sagittal: None,
            muscles: None,
            root: None,
            follow: None,
            fiber_length_limits: None,
            fiber_velocity_limit: None,
        }
    }
}

/// One phase under construction.
#[derive(Debug, Clone)]
pub struct PhaseBuilder {
    spec: PhaseSpec,
}

impl PhaseBuilder {
    /// A phase from `t0` to `tf` (each a number, which fixes it, or `(lower, upper)`).
    pub fn new(name: &str, t0: impl Into<Bounds>, tf: impl Into<Bounds>) -> PhaseBuilder {
        PhaseBuilder {
            spec: PhaseSpec {
                name: Some(name.into()),
                t0: t0.into(),
                tf: tf.into(),
                duration: None,
                constants: Default::default(),
                states: vec![],
                controls: vec![],
                aux: Default::default(),
                dynamics: Default::default(),
                path: vec![],
                integrals: vec![],
                mesh: None,
            },
        }
    }
    /// A state (in a model phase: bounds and boundary values of a model state, by name).
    pub fn state(mut self, s: StateSpec) -> PhaseBuilder {
        self.spec.states.push(s);
        self
    }
    /// A control with bounds.
    pub fn control(mut self, name: &str, lower: f64, upper: f64) -> PhaseBuilder {
        self.spec.controls.push(ControlSpec {
            name: name.into(),
            unit: None,
            lower: Some(lower),
            upper: Some(upper),
            guess: None,
        });
        self
    }
    /// ẋ of a state, as an expression.
    pub fn dynamics(mut self, state: &str, expr: &str) -> PhaseBuilder {
        self.spec.dynamics.insert(state.into(), expr.into());
        self
    }
    /// A named auxiliary expression.
    pub fn aux(mut self, name: &str, expr: &str) -> PhaseBuilder {
        self.spec.aux.insert(name.into(), expr.into());
        self
    }
    /// A path constraint `lower <= expr <= upper` at every collocation point.
    pub fn path(
        mut self,
        name: &str,
        expr: &str,
        lower: Option<f64>,
        upper: Option<f64>,
    ) -> PhaseBuilder {
        self.spec.path.push(PathSpec {
            name: Some(name.into()),
            expr: expr.into(),
            lower,
            upper,
        });
        self
    }
    /// This phase's own mesh.
    pub fn mesh(mut self, mesh: MeshSpec) -> PhaseBuilder {
        self.spec.mesh = Some(mesh);
        self
    }
    /// The phase as the problem file's struct, for settings the builder has no method for.
    pub fn spec_mut(&mut self) -> &mut PhaseSpec {
        &mut self.spec
    }
}

/// A problem under construction.
#[derive(Debug, Clone)]
pub struct ProblemBuilder {
    spec: ProblemSpec,
    dir: PathBuf,
}

impl ProblemBuilder {
    /// An empty problem; files it names (model, data, recordings) are relative to the current
    /// directory until [`ProblemBuilder::relative_to`] says otherwise.
    pub fn new(name: &str) -> ProblemBuilder {
        ProblemBuilder {
            spec: ProblemSpec {
                name: name.into(),
                description: None,
                reference: None,
                constants: Default::default(),
                data: Default::default(),
                parameters: vec![],
                phases: vec![],
                events: vec![],
                linkage: vec![],
                aux: Default::default(),
                objective: ObjectiveSpec {
                    minimize: None,
                    maximize: None,
                    costs: vec![],
                },
                solver: SolverSpec::default(),
                mesh: MeshSpec::default(),
                scaling: Default::default(),
                model: None,
                guess: None,
                track: None,
            },
            dir: PathBuf::from("."),
        }
    }
    /// The directory that relative file names are taken from.
    pub fn relative_to(mut self, dir: &Path) -> ProblemBuilder {
        self.dir = dir.to_path_buf();
        self
    }
    /// A musculoskeletal model: its phases get the model's states and controls.
    pub fn model(mut self, model: ModelUseSpec) -> ProblemBuilder {
        self.spec.model = Some(model);
        self
    }
    /// A named constant.
    pub fn constant(mut self, name: &str, value: f64) -> ProblemBuilder {
        self.spec.constants.insert(name.into(), value);
        self
    }
    /// A static parameter.
    pub fn parameter(mut self, name: &str, lower: f64, upper: f64, guess: f64) -> ProblemBuilder {
        self.spec.parameters.push(ParameterSpec {
            name: name.into(),
            lower: Some(lower),
            upper: Some(upper),
            guess: Some(guess),
        });
        self
    }
    /// The next phase.
    pub fn phase(mut self, p: PhaseBuilder) -> ProblemBuilder {
        self.spec.phases.push(p.spec);
        self
    }
    /// The end of phase `from` equals the start of `to` in every shared state (and time when
    /// `time`).
    pub fn link(mut self, from: &str, to: &str, time: bool) -> ProblemBuilder {
        self.spec.linkage.push(LinkageSpec {
            phases: [from.into(), to.into()],
            states: vec!["*".into()],
            time,
        });
        self
    }
    /// An event `expr == value`.
    pub fn event(mut self, name: &str, expr: &str, value: f64) -> ProblemBuilder {
        self.spec.events.push(EventSpec {
            name: Some(name.into()),
            expr: expr.into(),
            equals: Some(value),
            lower: None,
            upper: None,
        });
        self
    }
    /// Minimise an endpoint expression.
    pub fn minimize(mut self, expr: &str) -> ProblemBuilder {
        self.spec.objective.minimize = Some(expr.into());
        self
    }
    /// Maximise an endpoint expression.
    pub fn maximize(mut self, expr: &str) -> ProblemBuilder {
        self.spec.objective.maximize = Some(expr.into());
        self
    }
    /// A weighted cost term.
    pub fn cost(mut self, name: &str, weight: f64, kind: CostKind) -> ProblemBuilder {
        self.spec.objective.costs.push(CostSpec {
            name: name.into(),
            weight,
            kind,
        });
        self
    }
    /// ∫ Σ u² over every control of every phase (the muscle excitations of a model problem).
    pub fn effort(self, weight: f64) -> ProblemBuilder {
        let kind = CostKind::Effort(super::costs::effort::Effort::default());
        self.cost("effort", weight, kind)
    }
    /// The mesh of every phase: intervals × points, scheme; no refinement.
    pub fn mesh(mut self, intervals: usize, points: usize, scheme: SchemeSpec) -> ProblemBuilder {
        self.spec.mesh = MeshSpec {
            intervals,
            points,
            scheme,
            refine: false,
            ..MeshSpec::default()
        };
        self
    }
    /// Ipopt's tolerance.
    pub fn tolerance(mut self, tol: f64) -> ProblemBuilder {
        self.spec.solver.tolerance = tol;
        self
    }
    /// The problem as the problem file's struct, for settings the builder has no method for.
    pub fn spec_mut(&mut self) -> &mut ProblemSpec {
        &mut self.spec
    }
    /// The problem, ready for `problem::resolve`.
    pub fn build(self) -> SpecFile {
        SpecFile::from_spec(self.spec, &self.dir)
    }
}

impl SpecFile {
    /// A problem given as structs rather than text: files it names are relative to `dir`, and
    /// its errors are placed at the field path under the name `<rust:NAME>` (line 1; the column is
    /// that of the fault inside an expression, else 1: there is no text to point into).
    pub fn from_spec(spec: ProblemSpec, dir: &Path) -> SpecFile {
        SpecFile {
            path: PathBuf::from(format!("<rust:{}>", spec.name)),
            dir: dir.to_path_buf(),
            locator: Locator::default(),
            src: String::new(),
            spec,
        }
    }
}
