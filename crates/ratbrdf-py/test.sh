#!/usr/bin/env bash
# Builds the Python package into a fresh virtual environment and runs its
# pytest suite (CI runs this after `cargo test --workspace --release`, whose
# release build of the `ratbrdf` binary the parity tests call).
# Environment: RATBRDF_VENV (default target/pyenv) is the venv's folder.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="${RATBRDF_VENV:-$root/target/pyenv}"
python3 -m venv "$venv"

"$venv/bin/pip" install --quiet "maturin>=1.5,<2" numpy pytest "mitsuba>=3.5"
cargo build --release --quiet --bin ratbrdf --manifest-path "$root/Cargo.toml"
(cd "$here" && VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH" maturin develop --release --quiet)
RATBRDF_BIN="$root/target/release/ratbrdf" "$venv/bin/python" -m pytest -q -s "$here/tests"
