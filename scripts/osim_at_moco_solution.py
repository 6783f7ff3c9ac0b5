#!/usr/bin/env python3
"""OpenSim's own numbers at Moco's optimal squat-to-stand (issue 22's 1e-3 criterion).

For every point of docs/peers/moco_squat_to_stand.sto (Moco 4.6's solution, made by
scripts/moco_squat_to_stand.py), on the model as Moco's ModelProcessor makes it: each
muscle's path length, lengthening speed, tendon force, OpenSim's moment arms
(`GeometryPath::computeMomentArm`, i.e. the generalised forces of its point forces) and the
central differences of its length (−∂l/∂q, the patella's coupled coordinate moved with the
knee), and the coordinates' accelerations from OpenSim's forward dynamics at Moco's
excitations. Writes tests/osim_reference/moco_squat_to_stand_states.json; the test
`tests/osim_model.rs` reads it, so the tests need no OpenSim install.

    python3 -m venv /work/venv-opensim && /work/venv-opensim/bin/pip install opensim==4.6
    /work/venv-opensim/bin/python scripts/osim_at_moco_solution.py
"""

import json
import os
import sys

if "casadi" in sys.modules:
    raise SystemExit("do not import casadi in the same process as opensim")

import opensim as osim  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from moco_squat_to_stand import build_model  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STO = os.path.join(REPO, "docs", "peers", "moco_squat_to_stand.sto")
OUT = os.path.join(REPO, "tests", "osim_reference", "moco_squat_to_stand_states.json")
COORDINATES = ["hip_flexion_r", "knee_angle_r", "ankle_angle_r"]
COUPLED = {"knee_angle_r": "knee_angle_r_beta"}  # q_beta = −q_knee (the patella coupler)
STEP = 1e-6


def set_state(model, state, values):
    """Coordinates and speeds from one .sto row, then the coupler assembled."""
    coords = model.getCoordinateSet()
    for i in range(coords.getSize()):
        c = coords.get(i)
        path = c.getAbsolutePathString()
        c.setValue(state, values[path + "/value"], False)
        c.setSpeedValue(state, values[path + "/speed"])
    model.assemble(state)


def length_slope(model, state, muscle, name):
    """−∂l/∂q by central differences of OpenSim's length (the coupled coordinate follows)."""
    coords = model.getCoordinateSet()
    c = coords.get(name)
    q0 = c.getValue(state)
    lengths = []
    for dq in (STEP, -STEP):
        c.setValue(state, q0 + dq, False)
        if name in COUPLED:
            coords.get(COUPLED[name]).setValue(state, -(q0 + dq), False)
        model.realizePosition(state)
        lengths.append(muscle.getLength(state))
    c.setValue(state, q0, False)
    if name in COUPLED:
        coords.get(COUPLED[name]).setValue(state, -q0, False)
    return -(lengths[0] - lengths[1]) / (2 * STEP)


def main():
    model = build_model()
    state = model.initSystem()
    table = osim.TimeSeriesTable(STO)
    labels = list(table.getColumnLabels())
    times = table.getIndependentColumn()
    coords = model.getCoordinateSet()
    muscles = model.getMuscles()
    points = []
    for r in range(table.getNumRows()):
        row = table.getRowAtIndex(r)
        values = {labels[c]: row[c] for c in range(len(labels))}
        state.setTime(times[r])
        set_state(model, state, values)
        controls = osim.Vector(model.getNumControls(), 0.0)
        for i in range(muscles.getSize()):
            controls.set(i, values["/forceset/" + muscles.get(i).getName()])
        model.realizeVelocity(state)
        model.setControls(state, controls)
        model.realizeAcceleration(state)
        point = {
            "t": times[r],
            "q": {n: coords.get(n).getValue(state) for n in COORDINATES},
            "u": {n: coords.get(n).getSpeedValue(state) for n in COORDINATES},
            "udot": {n: coords.get(n).getAccelerationValue(state) for n in COORDINATES},
            "muscles": {},
        }
        for i in range(muscles.getSize()):
            m = muscles.get(i)
            point["muscles"][m.getName()] = {
                "excitation": controls.get(i),
                "length": m.getLength(state),
                "speed": m.getLengtheningSpeed(state),
                "force": m.getTendonForce(state),
                "path_points": m.getGeometryPath().getCurrentPath(state).getSize(),
                "moment_arm": {
                    n: m.getGeometryPath().computeMomentArm(state, coords.get(n))
                    for n in COORDINATES
                },
            }
        # the slopes last: they move the coordinates (and put them back)
        for i in range(muscles.getSize()):
            m = muscles.get(i)
            point["muscles"][m.getName()]["length_slope"] = {
                n: length_slope(model, state, m, n) for n in COORDINATES
            }
        points.append(point)
    doc = {
        "about": "OpenSim 4.6 at Moco's optimal squat-to-stand "
        "(docs/peers/moco_squat_to_stand.sto), model as scripts/moco_squat_to_stand.py "
        "processes it; made by scripts/osim_at_moco_solution.py",
        "opensim_version": osim.GetVersionAndDate(),
        "central_difference_step": STEP,
        "points": points,
    }
    with open(OUT, "w") as f:
        json.dump(doc, f, indent=1)
    print(f"{len(points)} points written to {OUT}")


if __name__ == "__main__":
    main()
