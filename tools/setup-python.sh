#!/usr/bin/env bash
# Create (or refresh) the repo's Python environment in <repo>/.venv and print SUMO_HOME.
#
#   tools/setup-python.sh            # idempotent; fast when nothing changed
#   PYTHON=python3.11 tools/setup-python.sh
#
# pip runs only when the stamp file .venv/.requirements.sha256 does not match
# the hash of tools/requirements.txt (plus the interpreter's version).
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/.." && pwd)"
venv="$root/.venv"
req="$here/requirements.txt"
stamp="$venv/.requirements.sha256"
python="${PYTHON:-python3}"

if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import sys' >/dev/null 2>&1; then
    rm -rf "$venv"
    "$python" -m venv "$venv"
fi

want="$( { sha256sum "$req" | cut -d' ' -f1; "$venv/bin/python" -c 'import sys; print(sys.version)'; } | sha256sum | cut -d' ' -f1)"
have="$(cat "$stamp" 2>/dev/null || true)"

if [ "$want" != "$have" ]; then
    rm -f "$stamp"
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req"
    # fail here, not later, if the pinned packages do not import
    "$venv/bin/python" -c 'import sumo, sumolib, libsumo, traci, fmpy, libcosimpy, numpy, pytest, casadi, jax, hj_reachability, ziglang, ray' \
        || { echo "setup-python: installed packages do not import" >&2; exit 1; }
    "$venv/bin/maturin" --version >/dev/null \
        || { echo "setup-python: maturin (the Python package's build) does not run" >&2; exit 1; }
    "$venv/bin/cargo-zigbuild" --version >/dev/null \
        || { echo "setup-python: cargo-zigbuild (the FMU's glibc 2.17 build) does not run" >&2; exit 1; }
    echo "$want" > "$stamp"
fi

"$venv/bin/python" -c 'import sumo; print(sumo.SUMO_HOME)'
