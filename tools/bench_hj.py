#!/usr/bin/env python3
"""Time per time step: hj_reachability (JAX, CPU, float32) against our solver (`ecam hj bench`)
on the same 6D (subsystem one) and 4D (subsystem two) grids, dynamics, scheme and CFL step.

    .venv/bin/python tools/bench_hj.py                 # reduced grids, about a minute
    .venv/bin/python tools/bench_hj.py --grid small    # the `ecam hj build --grid reduced` grids
    .venv/bin/python tools/bench_hj.py --grid full     # the paper's grids (several minutes)

Our cost per node is flat in the grid size, hj_reachability's grows (≈0.6 µs/node on the small
grids, ≈1.4 µs/node on the full 6D grid), so the ratio grows with the grid; docs/performance.md
lists all three.

Prints seconds per step for both and the ratio hj_reachability / ours (target ≥ 10).
The accuracy preset (default "low", hj_reachability's cheapest: first-order upwind + forward
Euler) applies to both. JIT compilation and first-touch page faults are excluded (one warm-up step each)."""

from __future__ import annotations

import argparse
import json
import subprocess
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
ECAM = REPO / "target" / "release" / "ecam"

GRIDS = {
    "small": {"relative6d": (11, 15, 7, 7, 7, 7), "road4d": (21, 21, 11, 21)},  # `ecam hj build --grid reduced`
    "reduced": {"relative6d": (15, 21, 9, 9, 9, 9), "road4d": (31, 31, 15, 31)},
    "full": {"relative6d": (21, 31, 11, 11, 11, 11), "road4d": (41, 41, 21, 41)},
}
R_MAX, A_MIN, A_MAX = np.pi / 4, -8.0, 4.0  # ecam-core's Unicycle defaults


def make_dynamics(hj, jnp):
    Box = hj.sets.Box

    class Relative6d(hj.ControlAndDisturbanceAffineDynamics):
        """Subsystem one: [x_rel, y_rel, psi_e, psi_o, u_e, u_o]; ego maximises, obstacle minimises."""

        def __init__(self):
            box = Box(jnp.array([-R_MAX, A_MIN]), jnp.array([R_MAX, A_MAX]))
            super().__init__("max", "min", box, box)

        def open_loop_dynamics(self, s, t):
            return jnp.array([s[5] * jnp.cos(s[3]) - s[4] * jnp.cos(s[2]), s[5] * jnp.sin(s[3]) - s[4] * jnp.sin(s[2]),
                              0.0, 0.0, 0.0, 0.0])

        def control_jacobian(self, s, t):
            return jnp.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0], [0.0, 0.0]])

        def disturbance_jacobian(self, s, t):
            return jnp.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])

    class Road4d(hj.ControlAndDisturbanceAffineDynamics):
        """Subsystem two: [x, y, psi, u]; the ego maximises, no disturbance."""

        def __init__(self):
            box = Box(jnp.array([-R_MAX, A_MIN]), jnp.array([R_MAX, A_MAX]))
            super().__init__("max", "min", box, Box(jnp.zeros(1), jnp.zeros(1)))

        def open_loop_dynamics(self, s, t):
            return jnp.array([s[3] * jnp.cos(s[2]), s[3] * jnp.sin(s[2]), 0.0, 0.0])

        def control_jacobian(self, s, t):
            return jnp.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])

        def disturbance_jacobian(self, s, t):
            return jnp.zeros((4, 1))

    return Relative6d(), Road4d()


def hj_time(kind: str, n, accuracy: str, dt: float, steps: int) -> float:
    import hj_reachability as hj
    import jax.numpy as jnp

    rel, road = make_dynamics(hj, jnp)
    if kind == "relative6d":
        lo, hi, periodic, dyn = [-15, -20, -np.pi, -np.pi, 0, 0], [15, 20, np.pi, np.pi, 25, 25], (2, 3), rel
    else:
        lo, hi, periodic, dyn = [-5, -5, -np.pi, 0], [25, 25, np.pi, 40], (2,), road
    grid = hj.Grid.from_lattice_parameters_and_boundary_conditions(hj.sets.Box(np.array(lo, float), np.array(hi, float)), n,
                                                                   periodic_dims=periodic)
    # any smooth initial values: the cost per step does not depend on them
    values = jnp.linalg.norm(grid.states[..., :2], axis=-1) - 3.0
    settings = hj.SolverSettings.with_accuracy(accuracy, hamiltonian_postprocessor=hj.solver.backwards_reachable_tube)
    hj.step(settings, dyn, grid, 0.0, values, -dt, progress_bar=False).block_until_ready()  # compile
    t0 = time.perf_counter()
    hj.step(settings, dyn, grid, 0.0, values, -dt * steps, progress_bar=False).block_until_ready()
    return (time.perf_counter() - t0) / steps


def ours(kind: str, n, accuracy: str, steps: int) -> dict:
    out = subprocess.run([str(ECAM), "hj", "bench", "--kind", kind, "--n", ",".join(map(str, n)), "--accuracy", accuracy,
                          "--steps", str(steps)], check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grid", default="reduced", choices=list(GRIDS), help="which grids (default: reduced)")
    ap.add_argument("--accuracy", default="low", choices=["low", "medium", "very_high"], help="scheme preset for both")
    ap.add_argument("--steps", type=int, default=10, help="time steps timed per solver")
    ap.add_argument("--only", choices=["relative6d", "road4d"], help="one problem only")
    args = ap.parse_args()
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "ecam-cli", "--bin", "ecam"], cwd=REPO, check=True)
    grids = GRIDS[args.grid]
    for kind, n in grids.items():
        if args.only and kind != args.only:
            continue
        o = ours(kind, n, args.accuracy, args.steps)
        t_hj = hj_time(kind, n, args.accuracy, o["dt"], args.steps)
        shape = "x".join(map(str, n))
        print(f"{kind} {shape} ({o['points']} nodes), accuracy {args.accuracy}, {args.steps} steps of {o['dt']:.4f} s: "
              f"hj_reachability {t_hj:.4f} s/step, ours {o['sec_per_step']:.4f} s/step ({o['threads']} threads), "
              f"ratio {t_hj / o['sec_per_step']:.1f}x")


if __name__ == "__main__":
    main()
