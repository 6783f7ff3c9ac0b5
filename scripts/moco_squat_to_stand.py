#!/usr/bin/env python3
"""Peer reference: OpenSim Moco's squat-to-stand predictive problem.

Builds the problem of /work/shared/models/osim/README.md ("A peer problem:
Moco's squat-to-stand"), which is Moco's own example (CMBBE2024 Demo 3,
opensim-core `exampleSquatToStand`), solves it with MocoCasADiSolver and
writes `docs/peers/moco_squat_to_stand.json` (objective, Ipopt status,
iterations, wall times, loads, solver settings, processed muscle parameters
and the solution arrays) plus the `.sto` Moco writes.

Differences from CMBBE2024 Demo 3 (on purpose, the README's problem):
  * the muscle paths stay the model's GeometryPaths (with wrap cylinders);
    Demo 3 replaces them by fitted polynomial FunctionBasedPaths;
  * the finite-difference scheme stays Moco's default ("central");
    Demo 3 sets "forward" (pass --fd-scheme forward to reproduce that).

Needs the `opensim` 4.6 wheel (bundles CasADi); do not import `casadi` here.
Usage:  nice -n 10 /work/venv-opensim/bin/python scripts/moco_squat_to_stand.py
"""

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np
import opensim as osim

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODEL = "/work/shared/models/osim/squatToStand_3dof9musc.osim"
OUT_DIR = os.path.join(REPO, "docs", "peers")


def build_model():
    """The README's ModelProcessor chain, in Demo 3's order."""
    proc = osim.ModelProcessor(MODEL)
    proc.append(osim.ModOpScaleMaxIsometricForce(2.0))
    proc.append(osim.ModOpReplaceMusclesWithDeGrooteFregly2016())
    proc.append(osim.ModOpIgnorePassiveFiberForcesDGF())
    proc.append(osim.ModOpIgnoreTendonCompliance())
    proc.append(osim.ModOpIgnoreActivationDynamics())
    proc.append(osim.ModOpScaleActiveFiberForceCurveWidthDGF(1.5))
    level = osim.Logger.getLevelString()
    osim.Logger.setLevelString("error")  # missing .vtp geometry warnings
    model = proc.process()
    model.initSystem()
    osim.Logger.setLevelString(level)
    return model


def build_study(fd_scheme, parallel, intervals=25, tolerance=1e-4):
    """MocoStudy with the README's bounds, goal and solver settings.

    The study gets its own freshly processed model: MocoProblem.setModel()
    takes ownership, so a model object must not be reused across studies.
    """
    study = osim.MocoStudy()
    study.setName("squat_to_stand_prediction")
    problem = study.updProblem()
    problem.setModel(build_model())
    problem.setTimeBounds(0, 1)
    problem.setStateInfo("/jointset/hip_r/hip_flexion_r/value", [-2, 0.5], -2, 0)
    problem.setStateInfo("/jointset/knee_r/knee_angle_r/value", [-2, 0], -2, 0)
    problem.setStateInfo(
        "/jointset/ankle_r/ankle_angle_r/value", [-0.75, 0.75], -0.5, 0
    )
    problem.setStateInfoPattern("/jointset/.*/speed", [], 0, 0)
    problem.addGoal(osim.MocoControlGoal("control_effort"))
    solver = study.initCasADiSolver()
    solver.set_num_mesh_intervals(intervals)
    solver.set_optim_convergence_tolerance(tolerance)
    solver.set_optim_constraint_tolerance(tolerance)
    if fd_scheme is not None:
        solver.set_optim_finite_difference_scheme(fd_scheme)
    if parallel is not None:
        solver.set_parallel(parallel)
    return study, solver


def solver_settings(solver):
    """Every solver property that shapes the NLP, as Moco will use it."""
    names = [
        "transcription_scheme",
        "num_mesh_intervals",
        "optim_finite_difference_scheme",
        "optim_hessian_approximation",
        "optim_convergence_tolerance",
        "optim_constraint_tolerance",
        "optim_max_iterations",
        "optim_sparsity_detection",
        "multibody_dynamics_mode",
        "kinematic_constraint_method",
        "enforce_constraint_derivatives",
        "interpolate_control_mesh_interior_points",
        "minimize_lagrange_multipliers",
        "scale_variables_using_bounds",
        "optim_solver",
    ]
    out = {n: getattr(solver, "get_" + n)() for n in names}
    vcb = solver.get_velocity_correction_bounds()
    out["velocity_correction_bounds"] = [vcb.getLower(), vcb.getUpper()]
    try:
        out["parallel_property"] = solver.get_parallel()
    except Exception:  # optional property left empty: Moco's default
        out["parallel_property"] = None
    out["OPENSIM_MOCO_PARALLEL"] = os.environ.get("OPENSIM_MOCO_PARALLEL")
    return out


def problem_bounds(study):
    """State and control bounds as Moco's MocoProblemRep resolved them."""
    rep = study.getProblem().createRep()
    states = {}
    for name in rep.createStateInfoNames():
        info = rep.getStateInfo(name)
        b, i, f = info.getBounds(), info.getInitialBounds(), info.getFinalBounds()
        states[name] = {
            "bounds": [b.getLower(), b.getUpper()],
            "initial": [i.getLower(), i.getUpper()] if i.isSet() else None,
            "final": [f.getLower(), f.getUpper()] if f.isSet() else None,
        }
    controls = {}
    for name in rep.createControlInfoNames():
        b = rep.getControlInfo(name).getBounds()
        controls[name] = [b.getLower(), b.getUpper()]
    return {"states": states, "controls": controls}


def muscle_parameters(model):
    """The DeGrooteFregly2016Muscle parameters after the ModelProcessor."""
    out = {}
    muscles = model.getMuscles()
    for i in range(muscles.getSize()):
        m = osim.DeGrooteFregly2016Muscle.safeDownCast(muscles.get(i))
        out[m.getName()] = {
            "max_isometric_force": m.get_max_isometric_force(),
            "optimal_fiber_length": m.get_optimal_fiber_length(),
            "tendon_slack_length": m.get_tendon_slack_length(),
            "pennation_angle_at_optimal": m.get_pennation_angle_at_optimal(),
            "max_contraction_velocity": m.get_max_contraction_velocity(),
            "fiber_damping": m.get_fiber_damping(),
            "active_force_width_scale": m.get_active_force_width_scale(),
            "passive_fiber_strain_at_one_norm_force":
                m.get_passive_fiber_strain_at_one_norm_force(),
            "tendon_strain_at_one_norm_force": m.get_tendon_strain_at_one_norm_force(),
            "ignore_passive_fiber_force": m.get_ignore_passive_fiber_force(),
            "ignore_tendon_compliance": m.get_ignore_tendon_compliance(),
            "ignore_activation_dynamics": m.get_ignore_activation_dynamics(),
            "min_control": m.getMinControl(),
            "max_control": m.getMaxControl(),
            "path_type": m.getPath().getConcreteClassName(),
        }
    return out


def machine():
    """nproc, uptime load, CPU model, as seen right now."""
    load = os.getloadavg()
    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "nproc": int(subprocess.check_output(["nproc"]).decode().strip()),
        "uptime": subprocess.check_output(["uptime"]).decode().strip(),
        "loadavg_1_5_15": list(load),
        "cpu": cpu,
        "niceness": os.nice(0),
        "python": sys.version.split()[0],
    }


def solve_captured(study):
    """study.solve() timed with perf_counter; C-level stdout (Ipopt) captured."""
    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 1)
        try:
            t0 = time.perf_counter()
            solution = study.solve()
            wall = time.perf_counter() - t0
        finally:
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)
        tmp.seek(0)
        log = tmp.read().decode(errors="replace")
    return solution, wall, log


def ipopt_summary(log):
    """A few numbers from Ipopt's own printout."""
    keys = {
        "Number of nonzeros in equality constraint Jacobian": "nnz_eq_jac",
        "Total number of variables": "n_variables",
        "Total number of equality constraints": "n_eq_constraints",
        "Total number of inequality constraints": "n_ineq_constraints",
        "Number of objective function evaluations": "n_f_evals",
        "Number of objective gradient evaluations": "n_grad_f_evals",
        "Number of equality constraint evaluations": "n_g_evals",
        "Number of equality constraint Jacobian evaluations": "n_jac_g_evals",
    }
    out = {}
    for line in log.splitlines():
        for k, v in keys.items():
            if line.strip().startswith(k):
                try:
                    out[v] = int(line.split("=")[-1].strip())
                except ValueError:
                    pass
        if line.startswith("EXIT:"):
            out["exit"] = line[5:].strip()
        if "Total seconds in IPOPT" in line or "Total CPU secs in IPOPT" in line:
            out[line.split("=")[0].strip()] = float(line.split("=")[-1].split()[0])
    for line in log.splitlines():
        if line.strip().startswith("Overall NLP error"):
            out["overall_nlp_error_scaled_unscaled"] = [
                float(x) for x in line.split()[-2:]
            ]
    return out


def simpson_objective(solution):
    """Recompute ∫ Σ e² by Simpson on Moco's HS grid (mesh, midpoint, mesh)."""
    t = solution.getTimeMat()
    u = solution.getControlsTrajectoryMat()
    f = np.sum(u**2, axis=1)
    total = 0.0
    for i in range(0, len(t) - 2, 2):
        h = t[i + 2] - t[i]
        total += h / 6.0 * (f[i] + 4.0 * f[i + 1] + f[i + 2])
    return total


def solution_arrays(solution):
    """time, states, controls, multipliers, slacks as plain lists."""
    def cols(names, mat):
        mat = np.atleast_2d(mat)
        return {n: mat[:, j].tolist() for j, n in enumerate(names)}

    t = np.asarray(solution.getTimeMat())
    out = {
        "time": t.tolist(),
        "states": cols(list(solution.getStateNames()),
                       solution.getStatesTrajectoryMat()),
        "controls": cols(list(solution.getControlNames()),
                         solution.getControlsTrajectoryMat()),
    }
    if solution.getNumMultipliers():
        out["multipliers"] = cols(list(solution.getMultiplierNames()),
                                  solution.getMultipliersTrajectoryMat())
    return out


def write_result(base, model, runs, first, first_log, settings, bounds):
    """Write the JSON (and the first run's Ipopt log); called after every run."""
    with open(os.path.join(OUT_DIR, base + "_ipopt.log"), "w") as f:
        f.write(first_log)
    result = {
        "what": "OpenSim Moco squat-to-stand (README problem), MocoCasADiSolver",
        "script": "scripts/moco_squat_to_stand.py",
        "model": MODEL,
        "opensim_version": osim.GetVersionAndDate(),
        "opensim_package": osim.__version__ if hasattr(osim, "__version__") else None,
        "model_operators": [
            "ModOpScaleMaxIsometricForce(2.0)",
            "ModOpReplaceMusclesWithDeGrooteFregly2016()",
            "ModOpIgnorePassiveFiberForcesDGF()",
            "ModOpIgnoreTendonCompliance()",
            "ModOpIgnoreActivationDynamics()",
            "ModOpScaleActiveFiberForceCurveWidthDGF(1.5)",
        ],
        "goal": {"MocoControlGoal": "control_effort", "weight": 1.0,
                 "exponent": 2, "divide_by_displacement": False,
                 "divide_by_duration": False, "divide_by_mass": False},
        "solver_settings": settings,
        "transcription_scheme": settings["transcription_scheme"],
        "bounds": bounds,
        "muscles": muscle_parameters(model),
        "objective": runs[0]["objective"],
        "objective_simpson_recomputed": simpson_objective(first),
        "status": runs[0]["status"],
        "success": runs[0]["success"],
        "iterations": runs[0]["iterations"],
        "wall_times_solve_s": [r["wall_time_solve_s"] for r in runs],
        "runs": runs,
        "solution": solution_arrays(first),
        "sto": "docs/peers/" + base + ".sto",
        "ipopt_log": "docs/peers/" + base + "_ipopt.log",
    }
    with open(os.path.join(OUT_DIR, base + ".json"), "w") as f:
        json.dump(result, f, indent=1)
    print("wrote", os.path.join(OUT_DIR, base + ".json"))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--fd-scheme", default=None,
                    help="central (Moco default) | forward (Demo 3) | backward")
    ap.add_argument("--parallel", type=int, default=None,
                    help="Moco 'parallel': 0 = 1 thread, 1 = all cores (default)")
    ap.add_argument("--tag", default="", help="suffix for the output names")
    ap.add_argument("--intervals", type=int, default=25, help="mesh intervals")
    ap.add_argument("--tolerance", type=float, default=1e-4,
                    help="optim convergence and constraint tolerance")
    args = ap.parse_args()

    os.makedirs(OUT_DIR, exist_ok=True)
    base = "moco_squat_to_stand" + (("_" + args.tag) if args.tag else "")
    model = build_model()  # only read (muscle parameters), never given away
    runs, first, first_log = [], None, None
    for k in range(args.repeats):
        study, solver = build_study(args.fd_scheme, args.parallel, args.intervals, args.tolerance)
        before = machine()
        solution, wall, log = solve_captured(study)
        after = machine()
        if solution.isSealed():
            solution.unseal()
        run = {
            "run": k + 1,
            "wall_time_solve_s": wall,
            "moco_solver_duration_s": solution.getSolverDuration(),
            "objective": solution.getObjective(),
            "status": solution.getStatus(),
            "success": bool(solution.success()),
            "iterations": solution.getNumIterations(),
            "machine_before": before,
            "machine_after": after,
            "ipopt": ipopt_summary(log),
        }
        print(json.dumps({k2: run[k2] for k2 in
                          ("run", "wall_time_solve_s", "objective", "status",
                           "iterations")}), flush=True)
        runs.append(run)
        if first is None:
            first, first_log = solution, log
            settings = solver_settings(solver)
            bounds = problem_bounds(study)
            sto = os.path.join(OUT_DIR, base + ".sto")
            solution.write(sto)
        else:
            run["max_abs_diff_vs_run1"] = float(np.max(np.abs(
                np.asarray(solution.getStatesTrajectoryMat())
                - np.asarray(first.getStatesTrajectoryMat()))))
        write_result(base, model, runs, first, first_log, settings, bounds)


if __name__ == "__main__":
    main()
