#!/usr/bin/env bash
# Quick start 1: install what is missing, build in release, solve the headline problem.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup.sh
export PATH="$HOME/.cargo/bin:$PATH"
cargo build --release --quiet
problem=problems/squat.yaml
[ -f "$problem" ] || problem=problems/benchmarks/brachistochrone.yaml
exec ./target/release/ocp solve "$problem" -o results/"$(basename "$problem" .yaml)" "$@"
