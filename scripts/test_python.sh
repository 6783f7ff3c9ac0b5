#!/usr/bin/env bash
# The Python package's tests: `pip install ./python` into a fresh venv, then pytest.
#
# Run by scripts/test.sh after `cargo test`. The package is built in cargo's dev profile
# (MATURIN_PEP517_ARGS), so that it reuses the library cargo test has just compiled; a user's
# `pip install ./python` builds the release profile.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! python3 -c "import venv, ensurepip" >/dev/null 2>&1; then
    echo "setup: installing python3-venv" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq python3-venv python3-pip >/dev/null
fi
venv=target/python-venv
rm -rf "$venv"
python3 -m venv "$venv"
"$venv/bin/pip" install -q --disable-pip-version-check pytest pandas
MATURIN_PEP517_ARGS="--profile dev" "$venv/bin/pip" install -q --disable-pip-version-check ./python
# from outside the source tree, so that the installed package is the one imported
cd python/tests
"../../$venv/bin/python" -m pytest -q -p no:cacheprovider .
