#!/usr/bin/env bash
# Builds the Python package into a virtual environment and runs its pytest
# suite (CI runs this after `cargo test --workspace --release`, whose release
# build of the `ratbrdf` binary the parity tests call).
#
# Environment: RATBRDF_VENV (default target/pyenv) is the venv's folder.
# `test.sh --venv-only` only creates the venv and installs the Python
# packages (CI runs that in the background while cargo compiles).
#
# The bindings are their own cargo workspace, but they build into the root
# workspace's target folder: with the same lockfile versions, features and
# release profile, cargo reuses the engine's dependencies compiled by
# `cargo test --release` instead of compiling them again.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="${RATBRDF_VENV:-$root/target/pyenv}"

if [ ! -x "$venv/bin/python" ] || [ ! -f "$venv/.ratbrdf-ready" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet "maturin>=1.5,<2" numpy pytest "mitsuba>=3.5"
  touch "$venv/.ratbrdf-ready"
fi
[ "${1:-}" = "--venv-only" ] && exit 0

export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}"
cargo build --release --quiet --bin ratbrdf --manifest-path "$root/Cargo.toml"
(cd "$here" && VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH" maturin develop --release --quiet)
RATBRDF_BIN="$CARGO_TARGET_DIR/release/ratbrdf" "$venv/bin/python" -m pytest -q -s "$here/tests"
