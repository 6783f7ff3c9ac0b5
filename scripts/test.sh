#!/usr/bin/env bash
# Quick start 2: install what is missing and run the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
# the end-to-end report test drives a real browser
export OCP_EXTRA_PACKAGES="chromium"
source scripts/setup.sh
export PATH="$HOME/.cargo/bin:$PATH"
cargo test --quiet "$@"
