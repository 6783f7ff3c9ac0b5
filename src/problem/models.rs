//! The model of a problem (a planar model or the closed-chain shoulder) and the states and
//! controls it generates for a phase.

use crate::biomech::geometry::Wrapping;
pub use crate::biomech::shoulder::gh::GH_CONTROLS;
use crate::biomech::shoulder::ocp::ShoulderOcp;
use crate::biomech::{Model, ModelSettings};
use crate::spec::{
    nearest, Bounds, ControlSpec, GuessSpec, ModelDynamicsSpec, PhaseSpec, SpecError, SpecFile,
    StateSpec, WrappingSpec,
};
use std::sync::Arc;

/// Which variables a tree model generates besides q, u and the excitations.
pub(super) struct ModelVariables {
    /// Acceleration controls `udot_<q>` (implicit skeletal dynamics).
    pub implicit: bool,
    /// Activation states `a_<muscle>`.
    pub activation_dynamics: bool,
}

/// The states and controls of a model phase: the model's, with the phase's entries overriding
/// bounds, boundary values and guesses by name.
pub(super) fn model_variables(
    file: &SpecFile,
    pp: &str,
    ps: &PhaseSpec,
    m: &Model,
    kind: ModelVariables,
) -> Result<(Vec<StateSpec>, Vec<ControlSpec>), SpecError> {
    let st = |name: &str,
              lower: Option<f64>,
              upper: Option<f64>,
              unit: &str,
              guess: Option<GuessSpec>| StateSpec {
        name: name.to_string(),
        unit: Some(unit.to_string()),
        lower,
        upper,
        initial: Bounds::default(),
        final_: Bounds::default(),
        guess,
    };
    let mut states: Vec<StateSpec> = Vec::new();
    for c in &m.coordinates {
        states.push(st(&c.name, c.lower, c.upper, "rad", None));
    }
    for c in &m.coordinates {
        states.push(st(
            &c.speed,
            c.speed_lower,
            c.speed_upper,
            "rad/s",
            Some(GuessSpec::Constant(0.0)),
        ));
    }
    for mu in m.muscles.iter().filter(|_| kind.activation_dynamics) {
        states.push(st(
            &format!("a_{}", mu.name),
            Some(0.0),
            Some(1.0),
            "",
            Some(GuessSpec::Constant(0.1)),
        ));
    }
    let mut controls: Vec<ControlSpec> = m
        .muscles
        .iter()
        .map(|mu| ControlSpec {
            name: format!("e_{}", mu.name),
            unit: None,
            lower: Some(0.0),
            upper: Some(1.0),
            guess: Some(GuessSpec::Constant(0.1)),
        })
        .collect();
    if kind.implicit {
        for c in &m.coordinates {
            controls.push(ControlSpec {
                name: format!("udot_{}", c.name),
                unit: Some("rad/s^2".into()),
                lower: Some(-1000.0),
                upper: Some(1000.0),
                guess: Some(GuessSpec::Constant(0.0)),
            });
        }
    }
    apply_overrides(file, pp, ps, &m.name, &mut states, &mut controls)?;
    Ok((states, controls))
}

/// The phase's `states:` and `controls:` entries override the bounds, boundary values,
/// guesses and units of a model's generated variables (by name).
pub(super) fn apply_overrides(
    file: &SpecFile,
    pp: &str,
    ps: &PhaseSpec,
    model_name: &str,
    states: &mut [StateSpec],
    controls: &mut [ControlSpec],
) -> Result<(), SpecError> {
    for (i, u) in ps.states.iter().enumerate() {
        let Some(s) = states.iter_mut().find(|s| s.name == u.name) else {
            let hint = nearest(&u.name, states.iter().map(|s| s.name.as_str()))
                .map(|n| format!("; did you mean `{n}`?"))
                .unwrap_or_default();
            return Err(file.error_at(
                &format!("{pp}.states[{i}].name"),
                format!("the model '{}' has no state '{}'{hint}", model_name, u.name),
            ));
        };
        if u.lower.is_some() {
            s.lower = u.lower;
        }
        if u.upper.is_some() {
            s.upper = u.upper;
        }
        if u.initial != Bounds::default() {
            s.initial = u.initial;
        }
        if u.final_ != Bounds::default() {
            s.final_ = u.final_;
        }
        if u.guess.is_some() {
            s.guess = u.guess.clone();
        }
        if u.unit.is_some() {
            s.unit = u.unit.clone();
        }
    }
    for (i, u) in ps.controls.iter().enumerate() {
        let Some(c) = controls.iter_mut().find(|c| c.name == u.name) else {
            return Err(file.error_at(
                &format!("{pp}.controls[{i}].name"),
                format!("the model '{}' has no control '{}'", model_name, u.name),
            ));
        };
        if u.lower.is_some() {
            c.lower = u.lower;
        }
        if u.upper.is_some() {
            c.upper = u.upper;
        }
        if u.guess.is_some() {
            c.guess = u.guess.clone();
        }
    }
    Ok(())
}

/// The model of a problem: a planar model, or the closed-chain shoulder with the problem's
/// settings.
pub(super) fn load_models(
    file: &SpecFile,
) -> Result<(Option<Arc<Model>>, Option<Arc<ShoulderOcp>>), SpecError> {
    let Some(m) = &file.spec.model else {
        return Ok((None, None));
    };
    let settings = ModelSettings {
        mass_scale: m.mass_scale,
        activation: m.activation,
        passive_muscle_forces: m.passive_muscle_forces,
        max_isometric_force_scale: m.max_isometric_force_scale,
        active_force_width_scale: m.active_force_width_scale,
        fiber_damping: m.fiber_damping,
        wrapping: m.wrapping.map(|w| match w {
            WrappingSpec::Exact => Wrapping::Exact,
            WrappingSpec::Opensim => Wrapping::Opensim,
        }),
    };
    if let Err((field, msg)) = settings.check() {
        return Err(file.error_at(&format!("model.{field}"), msg));
    }
    if m.activation_dynamics == Some(false) {
        reject_fields(
            file,
            &[("activation", m.activation.is_some())],
            "the activation time constants; without activation dynamics \
             (`activation_dynamics: false`) there are none",
        )?;
    }
    let model_path = file.dir.join(&m.file);
    let located = |e: SpecError| {
        if e.line == 1 && e.column == 1 && e.path.is_empty() {
            // name the path as resolved: a problem copied without its model says where the
            // model was looked for
            let message = match e.message.strip_prefix("cannot read the model file") {
                Some(why) => format!(
                    "cannot read the model file {}{why} (the path is relative to the problem \
                     file's folder)",
                    model_path.display()
                ),
                None => e.message,
            };
            file.error_at("model.file", message)
        } else {
            e
        }
    };
    if model_path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("osim"))
    {
        // read it, so that a broken file gets its own located error first
        let o = crate::biomech::osim::load_osim(&model_path).map_err(|e| {
            if e.message.starts_with("cannot read") {
                located(e)
            } else {
                e
            }
        })?;
        let o = match &m.root {
            None => o,
            Some(root) => {
                if !o.skeleton.bodies.iter().any(|(b, _)| b == root) {
                    let hint = crate::spec::nearest(
                        root,
                        o.skeleton.bodies.iter().map(|(b, _)| b.as_str()),
                    )
                    .map(|n| format!("; did you mean `{n}`?"))
                    .unwrap_or_default();
                    let msg = format!("the model has no body {root}{hint}");
                    return Err(file.error_at("model.root", msg));
                }
                crate::biomech::osim::load_osim_rooted(&model_path, Some(root))?
            }
        };
        let o = reduce_osim(file, m, &o)?;
        return Ok((Some(Arc::new(o.to_model(&settings))), None));
    }
    reject_fields(
        file,
        &[
            ("lock", m.lock.is_some()),
            ("sagittal", m.sagittal.is_some()),
            ("muscles", m.muscles.is_some()),
            ("root", m.root.is_some()),
            ("follow", m.follow.is_some()),
        ],
        "a setting of OpenSim models (.osim)",
    )?;
    match crate::biomech::load(&model_path, &settings).map_err(located)? {
        crate::biomech::AnyModel::Musculoskeletal(p) => {
            reject_fields(
                file,
                &[
                    ("reserve", m.reserve.is_some()),
                    ("body_mass_kg", m.body_mass_kg.is_some()),
                    ("gh_stability", m.gh_stability.is_some()),
                ],
                &format!("a setting of the shoulder model; '{}' is planar", p.name),
            )?;
            Ok((Some(Arc::new(p)), None))
        }
        crate::biomech::AnyModel::Shoulder(s) => {
            reject_fields(
                file,
                &[
                    ("mass_scale", m.mass_scale.is_some()),
                    ("activation", m.activation.is_some()),
                    ("activation_dynamics", m.activation_dynamics.is_some()),
                    ("wrapping", m.wrapping.is_some()),
                ],
                &format!("a setting of planar models; '{}' is the shoulder", s.name),
            )?;
            if m.dynamics != ModelDynamicsSpec::Implicit {
                return Err(file.error_at_key(
                    "model.dynamics",
                    "the closed-chain shoulder has implicit dynamics only",
                ));
            }
            let reserve = m.reserve.unwrap_or(0.0);
            if !(reserve.is_finite() && reserve >= 0.0) {
                return Err(file.error_at(
                    "model.reserve",
                    format!("the reserve moment must be finite and ≥ 0 N·m, got {reserve}"),
                ));
            }
            let body_mass_kg = m.body_mass_kg.unwrap_or(75.0);
            if !(body_mass_kg.is_finite() && body_mass_kg > 0.0) {
                return Err(file.error_at(
                    "model.body_mass_kg",
                    format!("the body mass must be finite and > 0 kg, got {body_mass_kg}"),
                ));
            }
            Ok((
                None,
                Some(Arc::new(ShoulderOcp {
                    model: *s,
                    reserve,
                    passive: m.passive_muscle_forces.unwrap_or(false),
                    body_mass_kg,
                    gh_stability: m.gh_stability.unwrap_or(true),
                })),
            ))
        }
    }
}

/// The first given `model.<field>` of `fields` is an error: "`field` is <what>".
pub(super) fn reject_fields(
    file: &SpecFile,
    fields: &[(&str, bool)],
    what: &str,
) -> Result<(), SpecError> {
    match fields.iter().find(|(_, given)| *given) {
        Some((field, _)) => {
            Err(file.error_at_key(&format!("model.{field}"), format!("`{field}` is {what}")))
        }
        None => Ok(()),
    }
}

/// The variables of a shoulder phase (see [`Phase::shoulder`](super::Phase::shoulder)), with the phase's overrides.
pub(super) fn shoulder_variables(
    file: &SpecFile,
    pp: &str,
    ps: &PhaseSpec,
    sh: &ShoulderOcp,
) -> Result<(Vec<StateSpec>, Vec<ControlSpec>), SpecError> {
    let m = &sh.model;
    let st = |name: String, lower: f64, upper: f64, unit: &str, guess: Option<f64>| StateSpec {
        name,
        unit: Some(unit.to_string()),
        lower: Some(lower),
        upper: Some(upper),
        initial: Bounds::default(),
        final_: Bounds::default(),
        guess: guess.map(GuessSpec::Constant),
    };
    let ctl = |name: String, lower: f64, upper: f64, unit: &str, guess: f64| ControlSpec {
        name,
        unit: Some(unit.to_string()),
        lower: Some(lower),
        upper: Some(upper),
        guess: Some(GuessSpec::Constant(guess)),
    };
    // the DAS3 ranges are soft (passive moments beyond them): bounds 30° wider
    let wide = 30f64.to_radians();
    let mut states: Vec<StateSpec> = m
        .coordinates
        .iter()
        .map(|c| {
            st(
                c.name.clone(),
                c.range.0 - wide,
                c.range.1 + wide,
                "rad",
                None,
            )
        })
        .collect();
    for c in &m.coordinates {
        states.push(st(format!("u_{}", c.name), -50.0, 50.0, "rad/s", Some(0.0)));
    }
    for e in &m.elements {
        states.push(st(format!("a_{}", e.name), 0.0, 1.0, "", Some(0.05)));
    }
    let mut controls: Vec<ControlSpec> = m
        .elements
        .iter()
        .map(|e| ctl(format!("e_{}", e.name), 0.0, 1.0, "", 0.05))
        .collect();
    for c in &m.coordinates {
        controls.push(ctl(
            format!("udot_{}", c.name),
            -2000.0,
            2000.0,
            "rad/s^2",
            0.0,
        ));
    }
    for name in SHOULDER_CHAIN_FORCES {
        controls.push(ctl(name.to_string(), 0.0, 1e4, "N", 100.0));
    }
    if sh.reserve > 0.0 {
        for c in &m.coordinates {
            controls.push(ctl(format!("r_{}", c.name), -1.0, 1.0, "", 0.0));
        }
    }
    if sh.gh_rows() > 0 {
        // compression ≥ 0 inside the stability cone; the shears either way
        let n_lower = if sh.gh_stability { 0.0 } else { -1e4 };
        for (name, lower, guess) in [
            (GH_CONTROLS[0], n_lower, 100.0),
            (GH_CONTROLS[1], -1e4, 0.0),
            (GH_CONTROLS[2], -1e4, 0.0),
        ] {
            controls.push(ctl(name.to_string(), lower, 1e4, "N", guess));
        }
    }
    apply_overrides(file, pp, ps, &m.name, &mut states, &mut controls)?;
    Ok((states, controls))
}

/// The chain-force controls of a shoulder phase: TS and AI contact (compressive ≥ 0), conoid
/// (tensile ≥ 0), N.
pub const SHOULDER_CHAIN_FORCES: [&str; 3] = ["F_TS", "F_AI", "F_conoid"];

/// An OpenSim model with the problem's `lock`, `sagittal` and `muscles` applied.
fn reduce_osim(
    file: &SpecFile,
    m: &crate::spec::ModelUseSpec,
    o: &crate::biomech::osim::OsimModel,
) -> Result<crate::biomech::osim::OsimModel, SpecError> {
    let r = crate::biomech::osim::reduce::Reduction {
        lock: m
            .lock
            .iter()
            .flatten()
            .map(|(k, v)| (k.clone(), *v))
            .collect(),
        sagittal: m.sagittal.unwrap_or(false),
        muscles: m.muscles.clone(),
        follow: m
            .follow
            .iter()
            .flatten()
            .map(|(f, l)| (f.clone(), l.clone()))
            .collect(),
    };
    o.reduced(&r).map_err(|e| {
        let field = if e.starts_with("muscles") {
            "model.muscles"
        } else if e.starts_with("follow") {
            "model.follow"
        } else {
            "model.lock"
        };
        // the field path names the setting already
        let e = e
            .strip_prefix("lock: ")
            .or_else(|| e.strip_prefix("muscles: "))
            .or_else(|| e.strip_prefix("follow: "))
            .unwrap_or(&e);
        file.error_at(field, e)
    })
}
