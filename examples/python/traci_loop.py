"""ecam in your own SUMO loop: one ego driven by ``ecam.Controller`` in a plain libsumo loop.

The experiment is ``networks/highway-2lane/sumo-scenario-3.toml`` (case 0 of the paper's
scenario 3 in SUMO: a car stands in the ego's lane, a neighbour drives beside it), and the loop
is the one ``ecam sumo`` runs, written out in Python with ecam's functions: SUMO drives the ego
until the time to collision drops to 2 s, then ecam's MPC does, every 0.05 s, on its plant model
(RK4 sub-steps, ecam's collision check at each); ``moveToXY`` places the ego where the plant
put it. Once no threat has been seen for 1 s and the distances grow, the ego is handed back to
SUMO (``ecam sumo`` first steers it back to its lane's centre; this loop hands it back where
it is). The two rule breakers of the experiment lose control from t = 0 and are placed by the
loop too, their inputs known to the controller.

    .venv/bin/python examples/python/traci_loop.py --json out/traci-loop.json

prints the outcome, as ``ecam sumo networks/highway-2lane/sumo-scenario-3.toml --case 0`` does.
"""

from __future__ import annotations

import argparse
import json
import math
import tomllib
from pathlib import Path

import libsumo as traci  # the TraCI API in process; `import traci` works the same (slower)

import ecam

ROOT = Path(__file__).resolve().parents[2]
NET = ROOT / "networks" / "highway-2lane"
EXPERIMENT = tomllib.loads((NET / "sumo-scenario-3.toml").read_text())
# the experiment's TTC threshold and length; the bridge's defaults of `release` and `context_range`
TTC, T_MAX, SEED = EXPERIMENT["ttc"], EXPERIMENT["t_max"], EXPERIMENT["seed"]
RELEASE, CONTEXT = EXPERIMENT.get("release", 1.0), EXPERIMENT.get("context_range", 80.0)
EGO, BREAKERS = "ego", ["obstacle0", "obstacle1"]  # the breakers are the case's obstacles 0 and 1


def to_sumo(z, length):
    """ecam (centre, ψ rad CCW from east) -> SUMO (front bumper, degrees CW from north)."""
    x, y, psi = z[0], z[1], z[2]
    return x + 0.5 * length * math.cos(psi), y + 0.5 * length * math.sin(psi), (90.0 - math.degrees(psi)) % 360.0


def to_ecam(pos, angle, length):
    psi = math.remainder(math.radians(90.0 - angle), 2 * math.pi)
    if psi <= -math.pi:
        psi += 2 * math.pi
    return [pos[0] - 0.5 * length * math.cos(psi), pos[1] - 0.5 * length * math.sin(psi), psi]


def place(vid, z, length, keep_route=2):
    x, y, angle = to_sumo(z, length)
    traci.vehicle.moveToXY(vid, "", -1, x, y, angle, keep_route)


def time_to_collision(me, others, horizon, dt):
    """The first time on a grid of dt up to `horizon` at which `me` overlaps one of `others`,
    all predicted under their held inputs (as the bridge engages ecam); None if none does."""
    def reach(o):
        return o.state[3] * horizon + 0.5 * abs(o.inputs[1]) * horizon ** 2 + 0.5 * math.hypot(o.length, o.width)

    near = [o.copy() for o in others
            if math.hypot(o.state[0] - me.state[0], o.state[1] - me.state[1]) <= reach(me) + reach(o)]
    if not near:
        return None
    me = me.copy()
    for k in range(round(horizon / dt) + 1):
        if k > 0:
            for o in [me] + near:
                o.advance(dt, 1)
        if any(ecam.overlaps(me.corners(), o.corners()) for o in near):
            return k * dt
    return None


def inputs_at(schedule, t):
    u = schedule[0][1]
    for t0, ui in schedule:
        if t + 1e-9 >= t0:
            u = ui
    return list(u)


def run(case_index=0):
    case = ecam.Scenario.load(NET / EXPERIMENT["case"]).cases()[case_index]
    dt, substeps, model, body, road = case.dt, case.substeps, case.model, case.body, case.road
    ctrl = ecam.Controller(model=model, settings=json.loads(case.settings_json()), road=road, body=body)
    declared = {EGO: list(case.ego_state[:4]), **{b: list(o.state) for b, o in zip(BREAKERS, case.obstacles)}}
    schedules = dict(zip(BREAKERS, case.schedules))
    traci.start(["sumo", "-c", str(NET / EXPERIMENT["sumocfg"]), "--seed", str(SEED), "--scale", "0",
                 "--collision.action", "warn", "--collision.check-junctions", "true",
                 "--collision.mingap-factor", "0", "--no-step-log", "true"])
    try:
        # insertion: placed one step of straight motion before the declared states, then at them
        for vid, s in declared.items():
            traci.vehicle.add(vid, "r_east", "car", "now", "best", "base", repr(s[3]))
        dims = {v: (traci.vehicle.getLength(v), traci.vehicle.getWidth(v)) for v in declared}
        for vid, s in declared.items():
            place(vid, [s[0] - s[3] * dt * math.cos(s[2]), s[1] - s[3] * dt * math.sin(s[2]), s[2]], dims[vid][0])
        traci.simulationStep()
        traci.vehicle.subscribeContext(EGO, traci.constants.CMD_GET_VEHICLE_VARIABLE, CONTEXT,
                                       [traci.constants.VAR_POSITION, traci.constants.VAR_ANGLE, traci.constants.VAR_SPEED])
        for vid, s in declared.items():
            place(vid, s, dims[vid][0])
        traci.simulationStep()
        route = list(traci.vehicle.getRoute(EGO))
        z, u, mode = model.state_from_pose(declared[EGO]), [0.0, 0.0], "sumo"
        breakers = {b: list(declared[b]) for b in BREAKERS}  # their states; triggered at t = 0
        for b in BREAKERS:
            traci.vehicle.setLaneChangeMode(b, 0)
            traci.vehicle.setSpeedMode(b, 0)
        engaged_at = released_at = outcome = None
        last_threat, distances, samples = -math.inf, {}, []
        steps = round(T_MAX / dt)
        for k in range(steps):
            t = k * dt
            # the world as the ego sees it: its context, the breakers with their own speed and inputs
            around = {}
            for vid, v in (traci.vehicle.getContextSubscriptionResults(EGO) or {}).items():
                if vid == EGO:
                    continue
                if vid not in dims:  # a vehicle the experiment did not declare (background traffic)
                    dims[vid] = (traci.vehicle.getLength(vid), traci.vehicle.getWidth(vid))
                s = to_ecam(v[traci.constants.VAR_POSITION], v[traci.constants.VAR_ANGLE], dims[vid][0])
                speed = breakers[vid][3] if vid in breakers else traci.vehicle.getSpeed(vid)
                inputs = inputs_at(schedules[vid], t) if vid in schedules else [0.0, 0.0]
                around[vid] = ecam.Obstacle(s + [speed], inputs, *dims[vid])
            for b, s in breakers.items():
                if b not in around and math.hypot(s[0] - z[0], s[1] - z[1]) <= CONTEXT:
                    around[b] = ecam.Obstacle(s, inputs_at(schedules[b], t), *dims[b])
            obstacles = list(around.values())
            if mode == "sumo" and k > 0:
                s = to_ecam(traci.vehicle.getPosition(EGO), traci.vehicle.getAngle(EGO), dims[EGO][0])
                s[2] = z[2] + math.remainder(s[2] - z[2], 2 * math.pi)
                v = traci.vehicle.getSpeed(EGO)
                u, z = [(s[2] - z[2]) / dt, (v - z[3]) / dt], model.state_from_pose(s + [v])
            now = {vid: math.hypot(o.state[0] - z[0], o.state[1] - z[1]) for vid, o in around.items()}
            now = {vid: d for vid, d in now.items() if d < 50.0}
            growing = all(d >= distances.get(vid, -math.inf) - 1e-6 for vid, d in now.items())
            distances = now
            hit = ecam.check_collision(z, obstacles, body, road)
            if hit:
                outcome = {"result": "collision", "t": t, "with": _name(hit, list(around)), "driver_zone": hit["driver_zone"]}
                break
            # engagement: the time to collision; the threat is over after RELEASE s without one
            me = ecam.Obstacle(z[:4], [0.0, 0.0], body.length, body.width)
            me.inputs = u  # as estimated from SUMO's last step: unchecked (the bridge's TTC takes them as they are)
            ttc = time_to_collision(me, obstacles, TTC, dt)
            if ttc is not None and ttc <= TTC:
                last_threat = t
                if mode != "ecam":
                    mode, engaged_at = "ecam", engaged_at if engaged_at is not None else t
                    ctrl.reset()
            elif mode == "ecam" and t - last_threat >= RELEASE - 1e-9 and growing and \
                    traci.vehicle.getRoadID(EGO) in route:  # not on a junction's internal lane
                edge = traci.vehicle.getRoadID(EGO)
                traci.vehicle.setRoute(EGO, route[route.index(edge):])
                # where the step ends under the last inputs: SUMO takes the step's speed from the
                # displacement (a placement where the ego already is would stop it for a step)
                place(EGO, model.rk4(z, u, dt, substeps), dims[EGO][0], keep_route=1)
                traci.vehicle.setSpeed(EGO, -1)
                mode, released_at = "sumo", t
            if mode == "ecam":
                u = ctrl.step(z, obstacles).u.tolist()
            samples.append({"t": t, "state": list(z[:4]), "mode": mode, "u": u if mode == "ecam" else None, "ttc": ttc})
            if mode == "ecam":
                # the plant: RK4 sub-steps, the obstacles moved by their inputs, contact checked at each
                h = dt / substeps
                moved = [o.copy() for o in obstacles]
                for j in range(substeps):
                    z = model.rk4(z, u, h, 1)
                    for o in moved:
                        o.advance(h, 1)
                    hit = ecam.check_collision(z, moved, body, road)
                    if hit:
                        outcome = {"result": "collision", "t": t + (j + 1) * h, "with": _name(hit, list(around)),
                                   "driver_zone": hit["driver_zone"]}
                        break
                if outcome:
                    break
                place(EGO, z, dims[EGO][0])
            for b, s in breakers.items():
                o = ecam.Obstacle(s, inputs_at(schedules[b], t), *dims[b])
                o.advance(dt, substeps)
                breakers[b] = list(o.state)
                place(b, breakers[b], dims[b][0])
            traci.simulationStep()
        return {"outcome": outcome or {"result": "success", "t_end": steps * dt}, "engaged_at": engaged_at,
                "released_at": released_at, "samples": samples}
    finally:
        traci.close()


def _name(hit, ids):
    return ids[hit["index"]] if hit["with"] == "obstacle" else f"road boundary {hit['index']}"


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--case", type=int, default=0, help="case of scenario 3's grid (default 0)")
    p.add_argument("--json", help="write the outcome and the ego's samples here")
    a = p.parse_args()
    r = run(a.case)
    o = r["outcome"]
    what = (f"collision with {o['with']} at t = {o['t']:.2f} s" if o["result"] == "collision"
            else f"success (no collision until t = {o['t_end']:.2f} s)")
    print(f"ego: {what}; ecam engaged at t = {r['engaged_at']}, handed back at t = {r['released_at']}")
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps(r, indent=1))


if __name__ == "__main__":
    main()
