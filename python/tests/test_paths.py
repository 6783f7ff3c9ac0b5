"""inverse, simulate and sweep from Python: checked by physics and by the published optima."""

import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import ocp
from conftest import ROOT, SQUAT


def test_inverse_forces_reproduce_the_joint_torques(tmp_path):
    # IFDO: the muscle forces found at every frame must give the inverse-dynamics torques
    s = ocp.inverse(SQUAT, tmp_path / "inv")
    assert [p["phase"] for p in s["phases"]] == ["down", "up"]
    for p in s["phases"]:
        assert p["frames"] > 50 and p["frames_with_residuals"] == 0
        assert p["max_abs_residual"] < 1e-6
    assert (tmp_path / "inv" / "inverse.csv").is_file()


def test_the_solution_controls_resimulate_to_the_solution_states(squat, tmp_path):
    squat.write(tmp_path / "sol")
    s = ocp.simulate(SQUAT, tmp_path / "sim", controls=tmp_path / "sol", method="radau")
    worst = {d["state"]: d["max_abs"] for p in s["phases"] for d in p["deviation"]}
    # the collocation states are an O(h^3) approximation of the ODE's: 20 × 3 points per phase
    assert worst["q1"] < 5e-3 and worst["q2"] < 5e-3
    assert max(worst[k] for k in worst if k.startswith("a_")) < 5e-3
    # the end of the first phase is the via posture, in the simulation too
    final = s["phases"][0]["final_state"]
    assert abs(final["q1"] - math.radians(30)) < 5e-3


def test_a_sweep_of_the_via_angle_gives_the_published_optima(tmp_path):
    # squat.md §10.1, a(0) free: (30°, 60°) 0.1086, (35°, 60°) 0.2273, (40°, 60°) 0.5239
    r = ocp.sweep(
        SQUAT,
        tmp_path / "sweep",
        set={"phases.down.states.q1.final": ["30deg", "35deg", "40deg"]},
        jobs=2,
    )
    assert len(r) == 3 and r.all_converged
    np.testing.assert_allclose(r.objectives, [0.1086, 0.2273, 0.5239], atol=1e-4)
    # a point of the sweep is the same NLP as a single solve with the same setting
    one = ocp.solve(SQUAT, set={"phases.down.states.q1.final": "40deg"})
    assert abs(one.objective - r.objectives[2]) < 1e-9
    df = r.to_pandas()
    assert list(df["phases.down.states.q1.final"]) == pytest.approx(
        [math.radians(a) for a in (30, 35, 40)]
    )
    assert (tmp_path / "sweep" / "summary.csv").is_file()


def test_ctrl_c_stops_a_solve_and_raises_keyboard_interrupt():
    # a long solve (fine mesh, tight tolerance) in a child interpreter, interrupted by SIGINT
    code = textwrap.dedent(
        f"""
        import sys, time, ocp
        print("solving", flush=True)
        t = time.time()
        try:
            ocp.solve({str(SQUAT)!r}, intervals=300, tolerance=1e-14, max_iterations=3000,
                      progress=False)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            sys.exit(42)
        print("finished", time.time() - t, flush=True)
        """
    )
    child = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert child.stdout.readline().strip() == "solving"
    time.sleep(2.0)
    assert child.poll() is None, "the solve ended before it could be interrupted"
    sent = time.time()
    child.send_signal(signal.SIGINT)
    out, err = child.communicate(timeout=60)
    assert child.returncode == 42, (out, err)
    assert "interrupted" in out
    assert time.time() - sent < 20


def test_the_example_script_runs(tmp_path):
    # examples/squat.py: solve, plot (or print) and a 3-point sweep, from a clean directory
    r = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "squat.py")],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    assert "solved: objective 0.1086" in r.stdout
    for line in ["via q1 = 30 deg: solved, J = 0.1086\n", "via q1 = 35 deg: solved, J = 0.2273\n",
                 "via q1 = 40 deg: solved, J = 0.5239\n"]:
        assert line in r.stdout, r.stdout
