#!/usr/bin/env bash
# Issue 24's side-by-side table: the squat (problems/squat.yaml, 30°/60°, flipped LGR with 3
# points, tolerance 1e-8) solved by `ocp` (release build) and by the CasADi peer
# (../shared/peers/squat_casadi.py, CasADi 3.8.2 with its bundled Ipopt) on the same mesh, on
# this machine, in one run.
#
#   bash scripts/bench_peers.sh [INTERVALS ...]     (default: 10 20 40 80 160 320 640)
#
# Env: RUNS (median of, default 3), PEERS (default ../shared/peers), OUT (default
# target/bench_peers), OCP (an `ocp` binary to measure instead of building target/release/ocp). Writes $OUT/table.md (the table), $OUT/runs.json (every run) and prints
# the table. Run it on an otherwise idle machine: the ratios only hold for one machine in one
# run. Times:
# - ocp solve = Ipopt + callbacks (the NLP solve, the same span as CasADi's Ipopt call);
# - ocp end to end = the whole `ocp solve` process, with its solution files, plots and report,
#   against CasADi's script from before `import casadi` to the end of its Ipopt call.
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${RUNS:-3}
PEERS=${PEERS:-../shared/peers}
OUT=${OUT:-target/bench_peers}
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(10 20 40 80 160 320 640)
[ -f "$PEERS/squat_casadi.py" ] || { echo "bench_peers: no $PEERS/squat_casadi.py (set PEERS)" >&2; exit 2; }
mkdir -p "$OUT"
venv=target/bench-venv
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import casadi" 2>/dev/null; then
    echo "bench_peers: making $venv with casadi 3.8.2" >&2
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q casadi==3.8.2
fi
if [ -z "${OCP:-}" ]; then
    echo "bench_peers: building ocp (release)" >&2
    cargo build --release --quiet --bin ocp
    OCP=target/release/ocp
fi
exec "$venv/bin/python" - "$RUNS" "$PEERS" "$OUT" "$OCP" "${sizes[@]}" <<'EOF'
import json, os, statistics, subprocess, sys, time

runs, peers, out = int(sys.argv[1]), sys.argv[2], sys.argv[3]
ocp = os.path.abspath(sys.argv[4])
sizes = [int(s) for s in sys.argv[5:]]
rows, raw = [], []


def ocp_once(n):
    t0 = time.perf_counter()
    # the same fixed mesh as CasADi's, without the accuracy check (which CasADi does not do)
    p = subprocess.run([ocp, "solve", "problems/squat.yaml", "--intervals", str(n), "--no-refine",
                        "--accuracy", "inf", "--json", "-q", "-o", os.path.join(out, f"squat_{n}")], check=True, stdout=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    s = json.loads(p.stdout)
    t = s["timing_s"]
    return {"objective": s["objective"], "iterations": s["iterations"], "status": s["status"],
            "n_vars": s["nlp"]["variables"], "ipopt_s": t["ipopt"], "callbacks_s": t["callbacks"],
            "solve_s": t["ipopt"] + t["callbacks"], "total_s": wall}


def casadi_once(n):
    p = subprocess.run([sys.executable, os.path.join(peers, "squat_casadi.py"), "--intervals", str(n),
                        "--degree", "3", "--tol", "1e-8"], check=True, stdout=subprocess.PIPE, text=True)
    return json.loads(p.stdout.strip().splitlines()[-1])


def median(rs, key):
    return statistics.median(r[key] for r in rs)


for n in sizes:
    o = [ocp_once(n) for _ in range(runs)]
    c = [casadi_once(n) for _ in range(runs)]
    raw.append({"intervals": n, "ocp": o, "casadi": c})
    r = {"n": n, "vars": o[0]["n_vars"], "cvars": c[0]["n_vars"], "it": o[0]["iterations"],
         "cit": c[0]["iterations"], "J": o[0]["objective"], "cJ": c[0]["objective"],
         "ipopt": median(o, "ipopt_s"), "cb": median(o, "callbacks_s"), "solve": median(o, "solve_s"),
         "total": median(o, "total_s"), "csolve": median(c, "solve_wall_s"),
         "ctotal": median(c, "total_wall_s")}
    rows.append(r)
    print(f"bench_peers: {n} intervals: ocp {r['solve']:.3f} s ({r['it']} it), "
          f"CasADi {r['csolve']:.3f} s ({r['cit']} it)", file=sys.stderr)

head = ("| intervals/phase | variables ocp / CasADi | iterations ocp / CasADi | objective ocp / CasADi "
        "| ocp Ipopt s | ocp callbacks s | callbacks share | ocp solve s | CasADi Ipopt call s "
        "| solve ratio ocp/CasADi | end to end ocp s / CasADi s | end-to-end speed-up |")
lines = [head, "|" + "---|" * 12]
for r in rows:
    lines.append(
        f"| {r['n']} | {r['vars']} / {r['cvars']} | {r['it']} / {r['cit']} | {r['J']:.8f} / {r['cJ']:.8f} "
        f"| {r['ipopt']:.3f} | {r['cb']:.3f} | {100 * r['cb'] / r['solve']:.0f} % | {r['solve']:.3f} "
        f"| {r['csolve']:.3f} | {r['solve'] / r['csolve']:.2f} | {r['total']:.3f} / {r['ctotal']:.3f} "
        f"| {r['ctotal'] / r['total']:.1f}× |")
cpu = ""
try:
    cpu = next(l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name"))
except (OSError, StopIteration):
    pass
meta = (f"Median of {runs} runs each, {time.strftime('%Y-%m-%d')}, {os.cpu_count()} cores ({cpu}); "
        f"{subprocess.run([ocp, '--version'], stdout=subprocess.PIPE, text=True).stdout.strip()}, "
        "CasADi 3.8.2.")
table = "\n".join(lines) + "\n\n" + meta + "\n"
open(os.path.join(out, "table.md"), "w").write(table)
json.dump(raw, open(os.path.join(out, "runs.json"), "w"), indent=1)
print(table)
EOF
