"""Air3D: our level-set solver (``ecam hj air3d``) against hj_reachability on the same grid,
scheme (WENO5 + TVD-RK3, Lax-Friedrichs, CFL 0.75), horizon and tube (docs/hj.md).

Metric: V is a distance in metres (the capture radius minus the planar separation), so grid
accuracy is measured in position cells h = min(dx, dy): the max |V_ours - V_hj| over all nodes
and over the band |V_hj| < 1 m around the tube's boundary, and the share of nodes whose
membership of the backward reachable tube (V <= 0) differs."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO_ROOT, TOOLS_DIR

hj = pytest.importorskip("hj_reachability")
sys.path.insert(0, str(TOOLS_DIR))
import hj_cache  # noqa: E402

N = (51, 40, 50)
HORIZON = 1.0


def ours(tmp_path):
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "ecam-cli", "--bin", "ecam"], cwd=REPO_ROOT, check=True)
    out = tmp_path / "air3d.hjv"
    subprocess.run(
        [str(REPO_ROOT / "target/release/ecam"), "hj", "air3d", "--n", ",".join(map(str, N)), "--horizon", str(HORIZON),
         "--accuracy", "very_high", "--out", str(out)],
        cwd=REPO_ROOT, check=True, capture_output=True,
    )
    return hj_cache.read(out)


def theirs():
    import jax.numpy as jnp

    grid = hj.Grid.from_lattice_parameters_and_boundary_conditions(
        hj.sets.Box(np.array([-6.0, -10.0, -np.pi]), np.array([20.0, 10.0, np.pi])), N, periodic_dims=2)
    values = jnp.linalg.norm(grid.states[..., :2], axis=-1) - 5.0
    settings = hj.SolverSettings.with_accuracy("very_high", hamiltonian_postprocessor=hj.solver.backwards_reachable_tube)
    v = hj.step(settings, hj.systems.Air3d(), grid, 0.0, values, -HORIZON, progress_bar=False)
    return np.asarray(v), min(float(s) for s in grid.spacings[:2])


def test_air3d_matches_hj_reachability(tmp_path):
    header, v_ours = ours(tmp_path)
    v_hj, dx = theirs()
    assert v_ours.shape == v_hj.shape
    err = np.abs(v_ours.astype(np.float64) - v_hj)
    flips = np.mean((v_ours <= 0) != (v_hj <= 0))
    band = err[np.abs(v_hj) < 1.0].max()
    print(f"Air3D {N}, T = {HORIZON}: max |dV| = {err.max():.2e} m = {err.max() / dx:.3f} h, "
          f"near the boundary {band:.2e} m = {band / dx:.4f} h (h = {dx:.3f} m), "
          f"tube membership differs at {100 * flips:.3f} % of nodes, {header['build']['steps']} steps")
    # grid accuracy: the value functions agree to well within one cell everywhere, and tightly
    # around the tube's boundary
    assert err.max() < 0.1 * dx
    assert band < 0.01 * dx
    assert flips < 1e-3
    # and the tube really grew from the capture disc (the test is not vacuous)
    g = np.linalg.norm(np.stack(np.meshgrid(np.linspace(-6, 20, N[0]), np.linspace(-10, 10, N[1]), indexing="ij"), -1), axis=-1) - 5
    assert np.sum(v_hj <= 0) > 1.2 * N[2] * np.sum(g <= 0)
