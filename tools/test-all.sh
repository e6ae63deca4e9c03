#!/usr/bin/env bash
# Every test of ecam, set-up free: Rust unit and integration tests, formatting and lints, and
# the Python tests (SUMO networks with libsumo; the Python venv is created on first use).
set -euo pipefail
cd "$(dirname "$0")/.."
# The SUMO bridge (sumo-bridge/) embeds this venv's Python and calls its libsumo, and the CasADi
# peer test of ecam-cli runs its casadi: create the venv first, and build pyo3 against the
# interpreter that made it.
echo "== python venv (tools/setup-python.sh)"
bash tools/setup-python.sh
export PYO3_PYTHON="${PYO3_PYTHON:-$PWD/.venv/bin/python}"
echo "== cargo test (workspace)"
cargo test --workspace --all-targets
echo "== cargo doc tests"
cargo test --workspace --doc
echo "== lint: cargo fmt --check, cargo clippy -D warnings"
cargo xtask lint
echo "== import circles between modules (tools/check-imports.py)"
python3 tools/check-imports.py tools tools/study tools/hj tools/ga tools/batch
echo "== the Python package ecam (tools/python: maturin develop --release into the venv)"
VIRTUAL_ENV="$PWD/.venv" .venv/bin/maturin develop --release -q -m tools/python/Cargo.toml
echo "== python tests"
.venv/bin/python -m pytest tests/python -q
