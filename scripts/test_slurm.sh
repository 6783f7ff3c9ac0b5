#!/usr/bin/env bash
# Sweeps on a real Slurm, tested on one machine: brings up a single-node Slurm (Debian's
# slurm-wlm with munge; slurmctld and slurmd on localhost), submits examples/sweep_slurm.sh as
# a job array over shards of a small grid, waits, merges the shards with `ocp sweep merge`
# (the example's merge job), and checks the merged summary against a local `ocp sweep` of the
# same grid: the same points, objectives to 1e-9.
#
#   bash scripts/test_slurm.sh      # as root; needs target/release/ocp, or OCP=path/to/ocp
#
# Then a task is killed by scancel mid-sweep and resubmitted: --resume keeps the points it had
# finished and solves only the rest. scripts/test.sh runs this with the debug binary.
set -euo pipefail
cd "$(dirname "$0")/.."
OCP=${OCP:-$PWD/target/release/ocp}
[ -x "$OCP" ] || { echo "test_slurm: build first (cargo build --release), or set OCP" >&2; exit 2; }
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq slurm-wlm munge >/dev/null
fi
work=$(mktemp -d /tmp/ocp-slurm.XXXXXX)
conf=/etc/slurm/slurm.conf
mkdir -p /etc/slurm "$work/state" "$work/spool" /run/munge /var/log/munge /var/lib/munge
if [ ! -s /etc/munge/munge.key ]; then
    mkdir -p /etc/munge
    dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key 2>/dev/null
fi
chown -R munge:munge /etc/munge /run/munge /var/log/munge /var/lib/munge 2>/dev/null || true
chmod 400 /etc/munge/munge.key
pgrep -x munged >/dev/null || su -s /bin/sh munge -c "munged --force" || munged --force
cpus=$(nproc)
cat > "$conf" <<CONF
ClusterName=ocp-test
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
ReturnToService=2
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
JobAcctGatherType=jobacct_gather/none
NodeName=localhost CPUs=$cpus RealMemory=4000 State=UNKNOWN
PartitionName=test Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
cleanup() {
    scancel --user=root >/dev/null 2>&1 || true
    [ -f "$work/slurmd.pid" ] && kill "$(cat "$work/slurmd.pid")" 2>/dev/null || true
    [ -f "$work/slurmctld.pid" ] && kill "$(cat "$work/slurmctld.pid")" 2>/dev/null || true
}
trap cleanup EXIT
slurmctld -i
slurmd
for _ in $(seq 60); do
    sinfo -h -o %T 2>/dev/null | grep -qE "idle|mixed" && break
    sleep 1
done
sinfo
out="$work/sweep"
# the example's job array and merge job, on a 3 × 2 grid in 2 shards of 1 CPU each
export OCP OUT="$out" SHARDS=2 Q1="30deg,35deg,40deg" Q2="60deg,65deg"
mkdir -p "$work/logs"
submitted=$(sbatch --parsable --array=1-2 --cpus-per-task=1 --chdir="$PWD" \
    --output="$work/logs/slurm-%A_%a.out" examples/sweep_slurm.sh)
echo "array job $submitted"
for _ in $(seq 600); do
    [ -z "$(squeue -h -j "$submitted" 2>/dev/null)" ] && break
    sleep 1
done
"$OCP" sweep merge "$out"/shard-* -o "$out/merged" -q
"$OCP" sweep problems/squat.yaml --set "phases.down.states.q1.final=$Q1" \
    --set "phases.down.states.q2.final=$Q2" -j "$cpus" -q -o "$work/local"
python3 - "$out/merged/summary.json" "$work/local/summary.json" <<'PY'
import json, sys
merged, local = (json.load(open(p)) for p in sys.argv[1:])
m = {p["index"]: p for p in merged["points"]}
l = {p["index"]: p for p in local["points"]}
assert sorted(m) == sorted(l) == list(range(6)), (sorted(m), sorted(l))
for i in l:
    assert m[i]["settings"] == l[i]["settings"], i
    assert m[i]["status"] == l[i]["status"] == "solved", (m[i]["status"], l[i]["status"])
    assert abs(m[i]["objective"] - l[i]["objective"]) <= 1e-9, (i, m[i]["objective"], l[i]["objective"])
print(f"test_slurm: 6 points, merged Slurm shards equal the local sweep to 1e-9")
PY
# a task killed by scancel mid-sweep, resubmitted: --resume keeps its finished points
finished() { ls "$1"/points/*/point.json 2>/dev/null | wc -l; }
export OUT="$work/resume" SHARDS=1 Q1="30deg:40deg:1deg" Q2="60deg"
first=$(sbatch --parsable --array=1-1 --cpus-per-task=1 --chdir="$PWD" \
    --output="$work/logs/resume-%A_%a.out" examples/sweep_slurm.sh)
for _ in $(seq 3000); do
    [ "$(finished "$OUT/shard-1")" -ge 2 ] && break
    sleep 0.1
done
scancel "$first"
for _ in $(seq 100); do [ -z "$(squeue -h -j "$first")" ] && break; sleep 0.2; done
before=$(finished "$OUT/shard-1")
[ "$before" -lt 11 ] || { echo "test_slurm: the task ended before scancel could stop it" >&2; exit 1; }
again=$(sbatch --parsable --array=1-1 --cpus-per-task=1 --chdir="$PWD" \
    --output="$work/logs/resume2-%A_%a.out" examples/sweep_slurm.sh)
for _ in $(seq 600); do [ -z "$(squeue -h -j "$again")" ] && break; sleep 1; done
python3 - "$OUT/shard-1/summary.json" "$before" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); before = int(sys.argv[2])
assert len(s["points"]) == 11 and s["converged"] == 11, (len(s["points"]), s["converged"])
assert s["solved_now"] <= 11 - before, (s["solved_now"], before)
print(f"test_slurm: cancelled after {before} of 11 points; the resubmitted task solved {s['solved_now']}, kept the rest")
print("test_slurm: 2 passed, 0 failed")
PY
