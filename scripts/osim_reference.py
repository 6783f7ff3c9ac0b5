#!/usr/bin/env python3
"""Reference numbers from OpenSim itself for the .osim import tests (issue 22).

Loads each model of shared/models/osim with OpenSim's Python package, draws random
states with a fixed seed, and writes tests/osim_reference/<model>.json: the model's
coordinates, bodies, muscles, joints, and per state the body poses, muscle lengths,
moment arms, path points, mass matrix and inverse-dynamics forces, plus sanity checks.

Run it in a virtual environment that has `opensim` (4.6) and numpy, and NOT casadi
(the opensim wheel bundles its own CasADi library):

    python3 -m venv /work/venv-opensim && /work/venv-opensim/bin/pip install opensim==4.6
    /work/venv-opensim/bin/python scripts/osim_reference.py \
        --models-dir /work/shared/models/osim --out tests/osim_reference

Optional: model stems as positional arguments to do only those.
"""

import argparse
import collections
import json
import math
import os
import sys
import xml.etree.ElementTree as ET

import numpy as np

if "casadi" in sys.modules:
    raise SystemExit("do not import casadi in the same process as opensim")

import opensim as osim  # noqa: E402

SEED = 20260122
MODELS = [
    "arm26",
    "leg6dof9musc",
    "gait10dof18musc",
    "squatToStand_3dof9musc",
    "LaiUhlrich2022_scaled",
    "das3",
]
# States per model: 10 each (LaiUhlrich2022_scaled, the largest, is 1.5 MB); lower one here
# if a file would grow past ~2 MB, and the file's notes say so.
N_STATES = collections.defaultdict(lambda: 10)

H_LENGTH = 1e-6  # central differences of muscle lengths (m per rad or m)
H_ENERGY = 1e-5  # central differences of the potential energy
HUGE_ROT = 2.0 * math.pi + 0.5  # a rotational range wider than this is "huge"
HUGE_TRANS = 2.5  # a translational range wider than this (m) is "huge"

MOTION = {1: "rotational", 2: "translational", 3: "coupled"}


# ----------------------------------------------------------------------------- helpers
def vec3(v):
    return [float(v.get(i)) for i in range(3)]


def vecn(v):
    return [float(v.get(i)) for i in range(v.size())]


def rot(R):
    return [[float(R.get(i, j)) for j in range(3)] for i in range(3)]


def matrix(M):
    return np.array([[M.get(i, j) for j in range(M.ncol())] for i in range(M.nrow())])


def finite(x):
    """JSON has no inf: non-finite numbers become null."""
    return float(x) if math.isfinite(x) else None


def to_json(obj, indent=0, key=None):
    """Dicts one key a line; lists of numbers (and lists of such lists, up to a
    matrix) on one line. Floats by repr (Python's shortest round-trip form)."""
    pad = "  " * indent

    def flat(o):
        if isinstance(o, (list, tuple)):
            return all(flat(x) and not isinstance(x, dict) for x in o) and (
                all(not isinstance(x, (list, tuple)) for x in o)
                or all(isinstance(x, (list, tuple)) and all(not isinstance(y, (list, tuple)) for y in x) for x in o)
            )
        return not isinstance(o, dict)

    if isinstance(obj, dict):
        if not obj:
            return "{}"
        items = [
            pad + "  " + json.dumps(k) + ": " + to_json(v, indent + 1, k) for k, v in obj.items()
        ]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(obj, (list, tuple)):
        if flat(obj):
            return json.dumps(obj, allow_nan=False)
        items = [pad + "  " + to_json(v, indent + 1) for v in obj]
        return "[\n" + ",\n".join(items) + "\n" + pad + "]"
    if isinstance(obj, (np.floating,)):
        obj = float(obj)
    if isinstance(obj, (np.integer,)):
        obj = int(obj)
    return json.dumps(obj, allow_nan=False)


def clean(o):
    """numpy -> python, non-finite floats -> None."""
    if isinstance(o, dict):
        return {k: clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [clean(v) for v in o]
    if isinstance(o, np.ndarray):
        return clean(o.tolist())
    if isinstance(o, (np.floating, float)):
        return finite(float(o))
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    return o


# ----------------------------------------------------------------------------- XML scan
def xml_inventory(path):
    """Every OpenSim object class in the file (element tags that start with a capital
    letter), with counts; per CustomJoint the spatial-transform axes and their functions;
    per joint its frames; wrap objects per body; path point classes."""
    tree = ET.parse(path)
    root = tree.getroot()
    model_el = root.find("Model")
    # skip <defaults>: it holds one template object per class, not part of the model
    parts = [ch for ch in model_el if ch.tag != "defaults"]
    classes = collections.Counter()
    for part in parts:
        for el in part.iter():
            if el.tag[:1].isupper():
                classes[el.tag] += 1

    def func_desc(el):
        """The function object held by el: a capitalised child, or one inside a
        <function> property element (MultiplierFunction, older files)."""
        for ch in el:
            if ch.tag == "function":
                return func_desc(ch)
            if ch.tag[:1].isupper():
                d = {"class": ch.tag}
                if ch.tag == "MultiplierFunction":
                    sc = ch.find("scale")
                    d["scale"] = float(sc.text) if sc is not None else 1.0
                    inner = ch.find("function")
                    if inner is not None:
                        d["function"] = func_desc(inner)
                elif ch.tag == "Constant":
                    v = ch.find("value")
                    d["value"] = float(v.text) if v is not None else 0.0
                elif ch.tag in ("LinearFunction", "PolynomialFunction"):
                    c = ch.find("coefficients")
                    d["coefficients"] = [float(x) for x in c.text.split()] if c is not None else []
                elif ch.tag in ("SimmSpline", "NaturalCubicSpline", "GCVSpline", "PiecewiseLinearFunction",
                                "PiecewiseConstantFunction"):
                    x = ch.find("x")
                    d["n_points"] = len(x.text.split()) if x is not None else 0
                return d
        return None

    def func_name(d):
        if d is None:
            return None
        return d["class"] + ("(" + func_name(d["function"]) + ")" if "function" in d else "")

    joints = []
    for jset in model_el.findall("JointSet"):
        objs = jset.find("objects")
        if objs is None:
            continue
        for j in objs:
            jd = {"name": j.get("name"), "class": j.tag}
            for tag in ("socket_parent_frame", "socket_child_frame"):
                e = j.find(tag)
                if e is not None:
                    jd[tag] = e.text.strip()
            frames = j.find("frames")
            if frames is not None:
                jd["offset_frames"] = []
                for fr in frames:
                    t = fr.find("translation")
                    o = fr.find("orientation")
                    p = fr.find("socket_parent")
                    jd["offset_frames"].append({
                        "name": fr.get("name"), "class": fr.tag,
                        "socket_parent": p.text.strip() if p is not None else None,
                        "translation": [float(x) for x in t.text.split()] if t is not None else None,
                        "orientation": [float(x) for x in o.text.split()] if o is not None else None,
                    })
            coords = j.find("coordinates")
            if coords is not None:
                jd["coordinates"] = [c.get("name") for c in coords if c.tag == "Coordinate"]
            st = j.find("SpatialTransform")
            if st is not None:
                axes = []
                for ta in st.findall("TransformAxis"):
                    a = ta.find("axis")
                    cn = ta.find("coordinates")
                    axes.append({
                        "name": ta.get("name"),
                        "coordinates": cn.text.split() if cn is not None and cn.text else [],
                        "axis": [float(x) for x in a.text.split()] if a is not None else None,
                        "function": func_desc(ta),
                    })
                jd["spatial_transform"] = axes
            joints.append(jd)

    wraps = []
    for body in model_el.find("BodySet").iter("Body"):
        ws = body.find("WrapObjectSet")
        if ws is None:
            continue
        objs = ws.find("objects")
        if objs is None:
            continue
        for w in objs:
            wraps.append({"name": w.get("name"), "class": w.tag, "body": body.get("name")})

    constraints = []
    for cset in model_el.findall("ConstraintSet"):
        objs = cset.find("objects")
        if objs is None:
            continue
        for c in objs:
            cd = {"name": c.get("name"), "class": c.tag}
            if c.tag == "CoordinateCouplerConstraint":
                cd["dependent_coordinate_name"] = (c.find("dependent_coordinate_name").text or "").strip()
                cd["independent_coordinate_names"] = (c.find("independent_coordinate_names").text or "").split()
                f = c.find("coupled_coordinates_function")
                cd["function"] = func_desc(f) if f is not None else None
                sf = c.find("scale_factor")
                cd["scale_factor"] = float(sf.text) if sf is not None else 1.0
            constraints.append(cd)

    # path points that are not fixed, and how the paths wrap
    moving, conditional, path_wraps = [], [], []
    for fs in model_el.findall("ForceSet"):
        for el in fs.iter():
            if el.tag == "MovingPathPoint":
                d = {"name": el.get("name")}
                for ax in "xyz":
                    sc = el.find("socket_%s_coordinate" % ax)
                    loc = el.find("%s_location" % ax)
                    d[ax] = {"coordinate": sc.text.strip() if sc is not None and sc.text else None,
                             "function": func_name(func_desc(loc)) if loc is not None else None}
                moving.append(d)
            elif el.tag == "ConditionalPathPoint":
                sc = el.find("socket_coordinate")
                rg = el.find("range")
                conditional.append({"name": el.get("name"),
                                    "coordinate": sc.text.strip() if sc is not None and sc.text else None,
                                    "range": [float(x) for x in rg.text.split()] if rg is not None else None})
            elif el.tag == "PathWrap":
                wo = el.find("wrap_object")
                me = el.find("method")
                rg = el.find("range")
                path_wraps.append({"name": el.get("name"), "wrap_object": wo.text.strip() if wo is not None else None,
                                   "method": me.text.strip() if me is not None else None,
                                   "range": [int(x) for x in rg.text.split()] if rg is not None else None})
    wrap_quadrants = {}
    for body in model_el.find("BodySet").iter("Body"):
        ws = body.find("WrapObjectSet")
        objs = ws.find("objects") if ws is not None else None
        for w in (objs if objs is not None else []):
            qd = w.find("quadrant")
            wrap_quadrants[w.get("name")] = qd.text.strip() if qd is not None and qd.text else "all"
    for w in wraps:
        w["quadrant"] = wrap_quadrants.get(w["name"])

    function_names = {"Constant", "LinearFunction", "MultiplierFunction", "SimmSpline", "NaturalCubicSpline",
                      "GCVSpline", "PolynomialFunction", "PiecewiseLinearFunction", "PiecewiseConstantFunction",
                      "StepFunction", "Sine", "FunctionAdapter", "ExpressionBasedFunction"}
    functions = sorted(k for k in classes if k in function_names)
    axis_functions = collections.Counter()
    for j in joints:
        for a in j.get("spatial_transform", []):
            axis_functions[func_name(a["function"]) + (" of " + ",".join(a["coordinates"])
                                                       if a["coordinates"] else " (no coordinate)")] += 1
    return {
        "document_version": root.get("Version"),
        "classes": dict(sorted(classes.items())),
        "joint_classes": dict(collections.Counter(j["class"] for j in joints)),
        "function_classes": functions,
        "joints": joints,
        "custom_joint_axis_functions": dict(sorted(axis_functions.items())),
        "wrap_objects": wraps,
        "path_wraps": path_wraps,
        "moving_path_points": moving,
        "conditional_path_points": conditional,
        "constraints": constraints,
    }


# ----------------------------------------------------------------------------- model
class Ref:
    def __init__(self, path, no_forces=False):
        self.model = osim.Model(path)
        if no_forces:
            fs = self.model.getForceSet()
            for i in range(fs.getSize()):
                fs.get(i).set_appliesForce(False)
        self.state = self.model.initSystem()
        m = self.model
        self.cs = m.getCoordinateSet()
        self.coords = [self.cs.get(i) for i in range(self.cs.getSize())]
        self.names = [c.getName() for c in self.coords]
        self.n = len(self.coords)
        self.couplers = []  # (dependent index, [independent indices], function, scale)
        cset = m.getConstraintSet()
        for i in range(cset.getSize()):
            c = osim.CoordinateCouplerConstraint.safeDownCast(cset.get(i))
            if c is None or not c.get_isEnforced():
                continue
            ind = c.getIndependentCoordinateNames()
            ind = [self.names.index(ind.get(k)) for k in range(ind.getSize())]
            dep = self.names.index(c.getDependentCoordinateName())
            scale = osim.PropertyHelper.getValueDouble(c.getPropertyByName("scale_factor"))
            self.couplers.append((dep, ind, c.getFunction(), scale))
        self.dependent = {d for d, _, _, _ in self.couplers}
        self.mobility_of = self._mobility_map()

    def _mobility_map(self):
        s = osim.State(self.state)
        mob = []
        for i, c in enumerate(self.coords):
            for c2 in self.coords:
                c2.setSpeedValue(s, 0.0)
            c.setSpeedValue(s, 1.0)
            u = np.array(vecn(s.getU()))
            k = int(np.argmax(np.abs(u)))
            assert abs(u[k] - 1.0) < 1e-15 and np.sum(np.abs(u)) == 1.0, (self.names[i], u)
            mob.append(k)
        assert sorted(mob) == list(range(self.state.getNU())), mob
        assert self.state.getNQ() == self.state.getNU()
        return mob

    # values in coordinate order <-> state vectors in mobility order
    def set_q(self, s, q):
        for c, v in zip(self.coords, q):
            c.setValue(s, float(v), False)

    def set_u(self, s, u):
        for c, v in zip(self.coords, u):
            c.setSpeedValue(s, float(v))

    def get_q(self, s):
        return np.array([c.getValue(s) for c in self.coords])

    def get_u(self, s):
        return np.array([c.getSpeedValue(s) for c in self.coords])

    def to_mobility(self, x):
        v = osim.Vector(len(x), 0.0)
        for i, k in enumerate(self.mobility_of):
            v.set(k, float(x[i]))
        return v

    def from_mobility(self, v):
        return np.array([v.get(k) for k in self.mobility_of])

    def coupling(self, q):
        """Dependent coordinates from the independent ones, with first and second
        derivatives: returns {dep: (value, grad{ind: d}, hess{(i,j): d2})}."""
        out = {}
        for dep, ind, f, scale in self.couplers:
            x = osim.Vector(len(ind), 0.0)
            for k, i in enumerate(ind):
                x.set(k, float(q[i]))
            val = scale * f.calcValue(x)
            grad = {i: scale * f.calcDerivative(osim.StdVectorInt([k]), x) for k, i in enumerate(ind)}
            hess = {(i, j): scale * f.calcDerivative(osim.StdVectorInt([k, l]), x)
                    for k, i in enumerate(ind) for l, j in enumerate(ind)}
            out[dep] = (val, grad, hess)
        return out

    def complete(self, q, u=None, udot=None):
        """Fill in dependent coordinates (speeds, accelerations) from the couplers."""
        q = np.array(q, dtype=float)
        for dep, (val, grad, hess) in self.coupling(q).items():
            q[dep] = val
            if u is not None:
                u[dep] = sum(g * u[i] for i, g in grad.items())
            if udot is not None:
                udot[dep] = sum(g * udot[i] for i, g in grad.items()) + sum(
                    h * u[i] * u[j] for (i, j), h in hess.items())
        return q


def sampling_ranges(ref):
    out = []
    for i, c in enumerate(ref.coords):
        lo, hi, d = c.getRangeMin(), c.getRangeMax(), c.getDefaultValue()
        mt = c.getMotionType()
        if c.getDefaultLocked():
            out.append(("locked", d, d))
            continue
        if i in ref.dependent:
            out.append(("dependent", None, None))
            continue
        trans = mt == 2
        width = hi - lo
        if not (math.isfinite(lo) and math.isfinite(hi)) or width > (HUGE_TRANS if trans else HUGE_ROT):
            r = 0.1 if trans else 1.0
            a = max(lo, d - r) if math.isfinite(lo) else d - r
            b = min(hi, d + r) if math.isfinite(hi) else d + r
            out.append(("huge range: default +- %g" % r, a, b))
        else:
            out.append(("range", lo, hi))
    return out


def muscle_lengths(ref, s, muscles):
    ref.model.realizePosition(s)
    return np.array([mu.getLength(s) for mu in muscles])


def run_model(stem, models_dir, n_states):
    path = os.path.join(models_dir, stem + ".osim")
    full = Ref(path)  # muscles and all forces as in the file
    bare = Ref(path, no_forces=True)  # every ForceSet element off: gravity only
    assert full.names == bare.names and full.mobility_of == bare.mobility_of
    m = full.model
    rng = np.random.default_rng(SEED)

    # --- static description
    coords = []
    for i, c in enumerate(full.coords):
        coords.append({
            "name": c.getName(),
            "motion_type": MOTION.get(c.getMotionType(), str(c.getMotionType())),
            "range": [finite(c.getRangeMin()), finite(c.getRangeMax())],
            "default_value": c.getDefaultValue(),
            "default_speed_value": c.getDefaultSpeedValue(),
            "locked": bool(c.getDefaultLocked()),
            "clamped": bool(c.getDefaultClamped()),
            "prescribed": bool(c.get_prescribed()),
            "dependent": i in full.dependent,
            "joint": c.getJoint().getName(),
            "joint_class": c.getJoint().getConcreteClassName(),
            "mobility_index": full.mobility_of[i],
        })
    bodies = []
    bs = m.getBodySet()
    for i in range(bs.getSize()):
        b = bs.get(i)
        bodies.append({
            "name": b.getName(),
            "mass": b.getMass(),
            "mass_center": vec3(b.getMassCenter()),
            "inertia_xx_yy_zz_xy_xz_yz": [float(b.get_inertia().get(k)) for k in range(6)],
        })
    body_objs = [bs.get(i) for i in range(bs.getSize())]
    ms = m.getMuscles()
    muscles_o = [ms.get(i) for i in range(ms.getSize())]
    muscles = []
    for mu in muscles_o:
        gp = mu.getGeometryPath()
        pps = gp.getPathPointSet()
        ws = gp.getWrapSet()
        muscles.append({
            "name": mu.getName(),
            "class": mu.getConcreteClassName(),
            "max_isometric_force": mu.getMaxIsometricForce(),
            "optimal_fiber_length": mu.getOptimalFiberLength(),
            "tendon_slack_length": mu.getTendonSlackLength(),
            "pennation_angle_at_optimal": mu.getPennationAngleAtOptimalFiberLength(),
            "max_contraction_velocity": mu.getMaxContractionVelocity(),
            "path_points": [{"name": pps.get(k).getName(), "class": pps.get(k).getConcreteClassName(),
                             "frame": pps.get(k).getParentFrame().getName()}
                            for k in range(pps.getSize())],
            "wraps": [ws.get(k).get_wrap_object() for k in range(ws.getSize())],
        })
    forces = m.getForceSet()
    other_forces = [{"name": forces.get(i).getName(), "class": forces.get(i).getConcreteClassName()}
                    for i in range(forces.getSize())
                    if osim.Muscle.safeDownCast(forces.get(i)) is None]
    couplers = [{"dependent": full.names[d], "independent": [full.names[i] for i in ind],
                 "function_class": f.getConcreteClassName(), "scale_factor": sc}
                for d, ind, f, sc in full.couplers]

    ranges = sampling_ranges(full)
    unlocked = [i for i, c in enumerate(full.coords) if not c.getDefaultLocked()]
    independent = [i for i in unlocked if i not in full.dependent]

    # --- states
    states = []
    chk = collections.defaultdict(float)
    chk["mass_matrix_min_eigenvalue"] = math.inf
    for key in ("moment_arm_entries_compared", "moment_arm_entries_off_by_over_1e-6",
                "moment_arm_entries_off_by_over_1e-3"):
        chk[key] = 0
    ma_worst = None
    ma_per = {}
    for k in range(n_states):
        q0 = np.array([c.getDefaultValue() for c in full.coords])
        u0 = np.zeros(full.n)
        a0 = np.zeros(full.n)
        for i, (kind, lo, hi) in enumerate(ranges):
            if kind in ("locked", "dependent"):
                continue
            q0[i] = rng.uniform(lo, hi)
            u0[i] = rng.uniform(-2.0, 2.0)
            a0[i] = rng.uniform(-5.0, 5.0)
        q0 = full.complete(q0)
        s = full.state
        full.set_q(s, q0)
        full.set_u(s, np.zeros(full.n))
        m.assemble(s)
        q = full.get_q(s)
        assembly_change = float(np.max(np.abs(q - q0)))
        # speeds and accelerations consistent with the couplers at the assembled q
        u = u0.copy()
        udot = a0.copy()
        full.complete(q, u, udot)
        full.set_u(s, u)
        m.realizeVelocity(s)
        u_err = float(np.max(np.abs(vecn(s.getUErr())))) if s.getUErr().size() else 0.0
        q_err = float(np.max(np.abs(vecn(s.getQErr())))) if s.getQErr().size() else 0.0
        chk["constraint_position_error_max"] = max(chk["constraint_position_error_max"], q_err)
        chk["constraint_velocity_error_max"] = max(chk["constraint_velocity_error_max"], u_err)
        chk["assembly_change_of_independent_q_max"] = max(
            chk["assembly_change_of_independent_q_max"],
            float(np.max(np.abs((q - q0)[independent]))) if independent else 0.0)

        m.realizePosition(s)
        body_pose = {b.getName(): {"origin": vec3(b.getPositionInGround(s)),
                                   "R": rot(b.getTransformInGround(s).R())} for b in body_objs}
        lengths = np.array([mu.getLength(s) for mu in muscles_o])
        m.realizeVelocity(s)
        lengthening = np.array([mu.getGeometryPath().getLengtheningSpeed(s) for mu in muscles_o])
        # moment arms (OpenSim's MomentArmSolver, constraint-aware) about every unlocked coordinate
        marm = np.zeros((len(muscles_o), len(unlocked)))
        for a, mu in enumerate(muscles_o):
            gp = mu.getGeometryPath()
            for b_, ci in enumerate(unlocked):
                marm[a, b_] = gp.computeMomentArm(s, full.coords[ci])
        path_pts = {}
        for mu in muscles_o:
            cp = mu.getGeometryPath().getCurrentPath(s)
            path_pts[mu.getName()] = {
                "points": [cp.get(j).getName() for j in range(cp.getSize())],
                "xyz": [vec3(cp.get(j).getLocationInGround(s)) for j in range(cp.getSize())]}

        # finite differences of the lengths: partial (other q held, couplers ignored) and
        # total (dependent coordinates follow the couplers)
        s2 = osim.State(s)
        dl_partial = np.zeros((len(muscles_o), len(unlocked)))
        dl_total = np.zeros((len(muscles_o), len(unlocked)))
        for b_, ci in enumerate(unlocked):
            for sign in (1.0, -1.0):
                qp = q.copy()
                qp[ci] += sign * H_LENGTH
                full.set_q(s2, qp)
                lp = muscle_lengths(full, s2, muscles_o)
                dl_partial[:, b_] += sign * lp / (2 * H_LENGTH)
                if ci in full.dependent:
                    lt = lp
                else:
                    qt = full.complete(qp)
                    full.set_q(s2, qt)
                    lt = muscle_lengths(full, s2, muscles_o)
                dl_total[:, b_] += sign * lt / (2 * H_LENGTH)
        ind_cols = [b_ for b_, ci in enumerate(unlocked) if ci not in full.dependent]
        if muscles_o and ind_cols:
            err = np.abs(marm[:, ind_cols] + dl_total[:, ind_cols])
            for a, mu in enumerate(muscles_o):
                ma_per[mu.getName()] = max(ma_per.get(mu.getName(), 0.0), float(err[a].max()))
            chk["moment_arm_entries_compared"] += int(err.size)
            chk["moment_arm_entries_off_by_over_1e-6"] += int((err > 1e-6).sum())
            chk["moment_arm_entries_off_by_over_1e-3"] += int((err > 1e-3).sum())
            e = float(err.max())
            if e > chk["moment_arm_vs_minus_dl_dq_max_abs"]:
                chk["moment_arm_vs_minus_dl_dq_max_abs"] = e
                a, b_ = np.unravel_index(np.argmax(err), err.shape)
                ma_worst = {"state": k, "muscle": muscles_o[a].getName(),
                            "coordinate": full.names[unlocked[ind_cols[b_]]],
                            "moment_arm": marm[a, ind_cols[b_]], "minus_dl_dq": -dl_total[a, ind_cols[b_]]}

        if muscles_o and ind_cols:
            ui = np.array([u[unlocked[b_]] for b_ in ind_cols])
            e = np.abs(lengthening + marm[:, ind_cols] @ ui)
            chk["lengthening_speed_vs_minus_moment_arm_dot_u_max_abs"] = max(
                chk["lengthening_speed_vs_minus_moment_arm_dot_u_max_abs"], float(e.max()))
            chk["lengthening_speed_vs_minus_dl_dq_dot_u_max_abs"] = max(
                chk["lengthening_speed_vs_minus_dl_dq_dot_u_max_abs"],
                float(np.abs(lengthening - dl_total[:, ind_cols] @ ui).max()))

        # mass matrix and inverse dynamics: gravity only (forces off)
        sb = bare.state
        bare.set_q(sb, q)
        bare.set_u(sb, u)
        bare.model.realizeVelocity(sb)
        M = osim.Matrix()
        bare.model.getMatterSubsystem().calcM(sb, M)
        Mn = matrix(M)
        chk["mass_matrix_asymmetry_max"] = max(chk["mass_matrix_asymmetry_max"],
                                               float(np.max(np.abs(Mn - Mn.T))))
        ev = float(np.min(np.linalg.eigvalsh(0.5 * (Mn + Mn.T))))
        chk["mass_matrix_min_eigenvalue"] = min(chk["mass_matrix_min_eigenvalue"], ev)
        ids = osim.InverseDynamicsSolver(bare.model)
        tau = bare.from_mobility(ids.solve(sb, bare.to_mobility(udot)))
        # gravity: ID at u = 0, udot = 0 equals dV/dq
        sg = osim.State(sb)
        bare.set_u(sg, np.zeros(full.n))
        bare.model.realizeVelocity(sg)
        tau_g = bare.from_mobility(osim.InverseDynamicsSolver(bare.model).solve(sg, osim.Vector(full.n, 0.0)))
        dV = np.zeros(full.n)
        for i in range(full.n):
            for sign in (1.0, -1.0):
                qp = q.copy()
                qp[i] += sign * H_ENERGY
                bare.set_q(sg, qp)
                bare.model.realizePosition(sg)
                dV[i] += sign * bare.model.calcPotentialEnergy(sg) / (2 * H_ENERGY)
        chk["gravity_id_vs_dV_dq_max_abs"] = max(chk["gravity_id_vs_dV_dq_max_abs"],
                                                 float(np.max(np.abs(tau_g - dV))))
        # M udot + c(q,u) - g(q): check the M part against the u = 0 solve
        tau_u0 = bare.from_mobility(osim.InverseDynamicsSolver(bare.model).solve(
            _with(bare, sb, q, np.zeros(full.n)), bare.to_mobility(udot)))
        Mperm = Mn[np.ix_(full.mobility_of, full.mobility_of)]
        chk["id_u0_vs_M_udot_plus_gravity_max_abs"] = max(
            chk["id_u0_vs_M_udot_plus_gravity_max_abs"], float(np.max(np.abs(tau_u0 - (Mperm @ udot + tau_g)))))

        states.append({
            "q": q, "u": u, "udot": udot,
            "body_origin_in_ground_and_R": body_pose,
            "muscle_length": lengths,
            "muscle_lengthening_speed": lengthening,
            "moment_arm": marm,
            "dl_dq_partial_fd": dl_partial,
            **({"dl_dq_total_fd": dl_total} if full.couplers else {}),
            "path_points_in_ground": path_pts,
            "mass_matrix_mobility_order": Mn,
            "inverse_dynamics": tau,
            "gravity_generalized_force_id_u0_udot0": tau_g,
            "potential_energy": bare.model.calcPotentialEnergy(_with(bare, sb, q, np.zeros(full.n))),
            "assembly_max_change": assembly_change,
        })
    chk = dict(chk)
    chk["moment_arm_worst"] = ma_worst
    # OpenSim's ellipsoid wrapping is not a length-minimising geodesic, so its
    # force-based moment arm differs from -dl/dq where an ellipsoid wrap is active
    ell = {w["name"] for w in xml_inventory(path)["wrap_objects"] if w["class"] == "WrapEllipsoid"}
    chk["moment_arm_vs_minus_dl_dq_max_abs_muscles_without_ellipsoid_wrap"] = max(
        [v for mu, v in ma_per.items() if not ell.intersection(
            next(x["wraps"] for x in muscles if x["name"] == mu))] or [0.0])
    chk["moment_arm_vs_minus_dl_dq_max_abs_muscles_without_wrap"] = max(
        [v for mu, v in ma_per.items() if not next(x["wraps"] for x in muscles if x["name"] == mu)] or [0.0])
    chk["muscles_with_moment_arm_discrepancy_over_1e-6"] = sorted(
        mu for mu, v in ma_per.items() if v > 1e-6)
    chk["moment_arm_vs_minus_dl_dq_per_muscle"] = ma_per
    return {
        "model": stem + ".osim",
        "opensim_version": osim.GetVersionAndDate(),
        "seed": SEED,
        "n_states": n_states,
        "units": "SI; angles rad, lengths m, masses kg, forces N, torques N m",
        "gravity": vec3(m.getGravity()),
        "coordinates": coords,
        "mobility_to_coordinate": [full.names[full.mobility_of.index(k)] for k in range(full.n)],
        "unlocked_coordinates": [full.names[i] for i in unlocked],
        "sampling": [{"coordinate": full.names[i], "how": kind, "range": [lo, hi]}
                     for i, (kind, lo, hi) in enumerate(ranges)],
        "coordinate_couplers": couplers,
        "bodies": bodies,
        "muscles": muscles,
        "other_forces": other_forces,
        "xml": xml_inventory(path),
        "checks": chk,
        "states": states,
    }


def _with(ref, s, q, u):
    s2 = osim.State(s)
    ref.set_q(s2, q)
    ref.set_u(s2, u)
    ref.model.realizeVelocity(s2)
    return s2


NOTES = [
    "q, u, udot, inverse_dynamics, gravity_* are in coordinate-set order (coordinates[]);"
    " mass_matrix_mobility_order is in SimTK mobility order: row/column k is coordinate"
    " mobility_to_coordinate[k] (coordinates[i].mobility_index gives the inverse map).",
    "q was drawn uniformly in each independent unlocked coordinate's range (see sampling),"
    " dependent (coupled) coordinates set from their CoordinateCouplerConstraint, then"
    " model.assemble(state); the q recorded is the one after assembly. u in [-2, 2],"
    " udot in [-5, 5] for independent coordinates; dependent u and udot follow the coupler"
    " (u_d = f' u_i, udot_d = f' udot_i + f'' u_i^2), so (q, u, udot) satisfy the constraints.",
    "inverse_dynamics: InverseDynamicsSolver.solve(state, udot) on a copy of the model with"
    " every ForceSet element disabled (muscles, actuators, ...): tau = M udot + c(q, u) - g(q),"
    " gravity included; constraint forces are NOT included (SimTK's"
    " calcResidualForceIgnoringConstraints). For a model with couplers, the reduced"
    " generalized force on an independent coordinate i is tau_i + sum_d (dq_d/dq_i) tau_d.",
    "moment_arm[muscle][j] is GeometryPath.computeMomentArm(state, coordinate) about"
    " unlocked_coordinates[j], with muscles in muscles[] order. OpenSim's MomentArmSolver"
    " follows the constraints: about an independent coordinate of a coupler it is the total"
    " -dl/dq_i with the dependent coordinate following. dl_dq_partial_fd is the central"
    " difference (h = 1e-6) of the length in one coordinate with all other q held (couplers"
    " ignored), the number an importer that keeps all coordinates would compute.",
    "muscle_lengthening_speed: GeometryPath.getLengtheningSpeed at (q, u). OpenSim computes it,"
    " like the moment arm, from the velocities of the current path points; it equals"
    " -sum_j moment_arm_j u_j (independent j) except on paths with two or more wraps, and"
    " where a wrap is active both can differ from d(length)/dt (see checks).",
    "body_origin_in_ground_and_R: Body.getPositionInGround, Body.getTransformInGround().R()"
    " (row-major, columns are the body axes in ground).",
    "path_points_in_ground: GeometryPath.getCurrentPath: active points only (conditional"
    " points out of range are absent; the tangent points of an active wrap appear as"
    " pwpt1, pwpt2), per muscle {points: names, xyz: locations in ground}.",
    "inertia: Body inertia property about the mass center in body axes (xx yy zz xy xz yz).",
]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("models", nargs="*", default=MODELS)
    ap.add_argument("--models-dir", default="/work/shared/models/osim")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "tests", "osim_reference"))
    args = ap.parse_args()
    osim.Logger.setLevelString("error")
    os.makedirs(args.out, exist_ok=True)
    for stem in args.models:
        n = N_STATES[stem]
        data = run_model(stem, args.models_dir, n)
        notes = list(NOTES)
        if n != 10:
            notes.append("only %d states (not 10) to keep the file under ~2 MB" % n)
        data["notes"] = notes
        if data["coordinate_couplers"]:
            notes.append("dl_dq_total_fd: like dl_dq_partial_fd but the dependent coordinates follow"
                         " the couplers (for a dependent coordinate's own column, the partial)")
        text = to_json(clean(data)) + "\n"
        out = os.path.join(args.out, stem + ".json")
        with open(out, "w") as fh:
            fh.write(text)
        c = data["checks"]
        print("%-24s %2d states %2d coords %3d muscles %7.0f kB  checks: %s" % (
            stem, n, len(data["coordinates"]), len(data["muscles"]), len(text) / 1e3,
            {k: v for k, v in c.items() if k not in ("moment_arm_worst", "moment_arm_vs_minus_dl_dq_per_muscle", "muscles_with_moment_arm_discrepancy_over_1e-6")}), flush=True)
        print("    worst moment arm:", c.get("moment_arm_worst"), flush=True)


if __name__ == "__main__":
    main()
