#!/usr/bin/env bash
# Installs what `ocp` needs on a Debian machine, idempotently and quietly when nothing is missing.
# Run as root. Used by both Quick-start commands in README.md and by .ci/run.
set -euo pipefail

APT_PACKAGES=(coinor-libipopt-dev pkg-config libclang-dev clang cmake g++ libssl-dev ${OCP_EXTRA_PACKAGES:-})

missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq "${missing[@]}" >/dev/null
fi

if ! command -v cargo >/dev/null 2>&1; then
  if [ -x "$HOME/.cargo/bin/cargo" ]; then
    export PATH="$HOME/.cargo/bin:$PATH"
  else
    echo "setup: no Rust toolchain found (cargo); install Rust 1.89 or newer with rustup" >&2
    exit 1
  fi
fi
# rustfmt and clippy are needed by the test command's lint steps.
if command -v rustup >/dev/null 2>&1; then
  for c in rustfmt clippy; do
    rustup component list --installed 2>/dev/null | grep -q "^$c" || rustup component add "$c" >/dev/null 2>&1 || true
  done
fi
