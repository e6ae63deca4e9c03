"""Drive one probe vehicle along every route of a SUMO config under libsumo.

Run as a separate process (libsumo holds one simulation per process):

    python tests/python/sumo_drive.py networks/highway-3lane/highway-3lane.sumocfg [max_sim_s]

Prints one line ``RESULT {json}`` with, per probe: the route, the start and last
positions, the odometer (m), and whether it arrived at the end of its route.
"""

from __future__ import annotations

import json
import os
import sys


def main() -> int:
    cfg = sys.argv[1]
    max_time = float(sys.argv[2]) if len(sys.argv) > 2 else 300.0
    if "SUMO_HOME" not in os.environ:
        import sumo

        os.environ["SUMO_HOME"] = sumo.SUMO_HOME
    import libsumo as ls

    ls.start([
        "sumo", "-c", cfg,
        "--step-length", "0.05",
        "--no-step-log", "true",
        "--duration-log.disable", "true",
        "--no-warnings", "true",
    ])
    try:
        routes = list(ls.route.getIDList())
        probes = {}
        for r in routes:
            vid = f"probe_{r}"
            ls.vehicle.add(vid, r, typeID="car", depart="now", departLane="best", departSpeed="max")
            probes[vid] = {"route": r, "edges": list(ls.route.getEdges(r)), "start": None,
                           "last": None, "distance": 0.0, "arrived": False, "depart_time": None}
        teleports = 0
        collisions = 0
        steps = 0
        while ls.simulation.getTime() < max_time:
            ls.simulationStep()
            steps += 1
            teleports += len(ls.simulation.getStartingTeleportIDList())
            collisions += len(ls.simulation.getCollidingVehiclesIDList())
            arrived = set(ls.simulation.getArrivedIDList())
            live = set(ls.vehicle.getIDList())
            for vid, p in probes.items():
                if p["arrived"]:
                    continue
                if vid in arrived:
                    p["arrived"] = True
                    continue
                if vid in live:
                    x, y = ls.vehicle.getPosition(vid)
                    if p["start"] is None:
                        p["start"] = [x, y]
                        p["depart_time"] = ls.simulation.getTime()
                    p["last"] = [x, y]
                    p["distance"] = ls.vehicle.getDistance(vid)
            if all(p["arrived"] for p in probes.values()):
                break
        out = {"time": ls.simulation.getTime(), "steps": steps, "teleports": teleports,
               "collisions": collisions, "probes": probes}
    finally:
        ls.close()
    print("RESULT " + json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
