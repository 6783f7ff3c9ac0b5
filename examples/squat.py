"""The squat from Python: solve problems/squat.yaml, plot the vastus force, sweep the via angle.

Install the package once (from the repository root): ``pip install ./python``; then
``python examples/squat.py``. The plot needs matplotlib (``pip install matplotlib``); without it
the script prints the peak forces instead.
"""

from pathlib import Path
import tempfile

import ocp

ROOT = Path(__file__).resolve().parents[1]
SQUAT = ROOT / "problems" / "squat.yaml"


def main() -> None:
    sol = ocp.solve(SQUAT, progress=True)
    print(f"{sol.status}: objective {sol.objective:.8f} (reference 0.10862), "
          f"{sol.iterations} iterations")
    for phase in sol.phases:
        peaks = {m[2:]: sol.output(phase, m).max() for m in sol.output_names(phase)
                 if m.startswith("F_")}
        print(phase, "peak forces (N):", {m: round(f) for m, f in peaks.items()})

    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no plot")
    else:
        fig, ax = plt.subplots(figsize=(6, 3.5))
        for phase in sol.phases:
            ax.plot(sol.time(phase), sol.output(phase, "F_VAS"), label=f"F_VAS ({phase})")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("vastus force (N)")
        ax.legend()
        fig.tight_layout()
        out = Path("squat_vastus.png")
        fig.savefig(out, dpi=120)
        print("plot:", out.resolve())

    with tempfile.TemporaryDirectory() as d:
        sweep = ocp.sweep(SQUAT, Path(d) / "sweep",
                          set={"phases.down.states.q1.final": ["30deg", "35deg", "40deg"]},
                          jobs=2)
        for p in sweep.points:
            q1 = p["settings"]["phases.down.states.q1.final"]
            print(f"via q1 = {q1 * 57.29577951:.0f} deg: {p['status']}, J = {p['objective']:.4f}")


if __name__ == "__main__":
    main()
