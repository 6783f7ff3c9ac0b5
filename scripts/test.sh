#!/usr/bin/env bash
# Quick start 2: install what is missing and run the whole test suite.
#
# Results must not depend on the BLAS behind Debian's MUMPS and Ipopt (issue 28): the whole
# suite runs with the reference BLAS, then the solver-heavy test binaries (benchmarks with
# published optima, optimality, refinement, the squat) run again with OpenBLAS. Each BLAS is
# picked per process with LD_LIBRARY_PATH, so the machine's own choice
# (update-alternatives) is left as it is.
set -euo pipefail
cd "$(dirname "$0")/.."
# the end-to-end report test drives a real browser; the reference BLAS and OpenBLAS, both
export OCP_EXTRA_PACKAGES="chromium libblas3 liblapack3 libopenblas0-serial"
source scripts/setup.sh
export PATH="$HOME/.cargo/bin:$PATH"
lib=/usr/lib/$(gcc -print-multiarch 2>/dev/null || echo x86_64-linux-gnu)
reference="$lib/blas:$lib/lapack"
openblas="$lib/openblas-serial"
LD_LIBRARY_PATH="$reference${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" cargo test --quiet "$@"
if [ $# -eq 0 ]; then
    echo "again with OpenBLAS ($openblas):"
    LD_LIBRARY_PATH="$openblas${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" cargo test --quiet \
        --test benchmarks --test optimality --test refinement --test squat
fi
if [ $# -eq 0 ]; then
    echo "the Python package (python/tests):"
    LD_LIBRARY_PATH="$reference${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" bash scripts/test_python.sh
fi
if [ $# -eq 0 ]; then
    echo "sweeps on a single-node Slurm (scripts/test_slurm.sh):"
    OCP="$PWD/target/debug/ocp" bash scripts/test_slurm.sh
fi
