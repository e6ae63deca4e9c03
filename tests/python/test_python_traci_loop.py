"""examples/python/traci_loop.py (ecam.Controller in a plain libsumo loop) gets what
``ecam sumo`` gets on networks/highway-2lane/sumo-scenario-3.toml: the same outcome (result,
time, what was hit), the same engagement, and the same ego states, to the last bit, for as long
as ecam drives it the same way (up to the bridge's hand-back phase, which the example replaces
by handing the ego straight back). Each run in its own process: libsumo is one simulation per
process."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("ecam")
pytest.importorskip("libsumo")

ROOT = Path(__file__).resolve().parents[2]
EXPERIMENT = ROOT / "networks" / "highway-2lane" / "sumo-scenario-3.toml"
# a success, a collision with the standing car, one with the neighbour (checked below)
CASES = {0: ("success", None), 2: ("collision", "obstacle0"), 10: ("collision", "obstacle1")}


@pytest.fixture(scope="module")
def ecam_sumo(sumo_home) -> str:
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "ecam-sumo", "--bin", "ecam-sumo"], cwd=ROOT, check=True)
    return str(ROOT / "target" / "release" / "ecam-sumo")


@pytest.mark.parametrize("case", sorted(CASES))
def test_traci_loop_gets_the_outcome_of_ecam_sumo(case, ecam_sumo, sumo_home, tmp_path):
    env = dict(os.environ, SUMO_HOME=str(sumo_home))
    ours, theirs = tmp_path / "traci.json", tmp_path / "sumo.json"
    subprocess.run([sys.executable, str(ROOT / "examples" / "python" / "traci_loop.py"), "--case", str(case),
                    "--json", str(ours)], cwd=tmp_path, env=env, check=True, capture_output=True)
    subprocess.run([ecam_sumo, str(EXPERIMENT), "--case", str(case), "--json", str(theirs)], cwd=ROOT, env=env,
                   check=True, capture_output=True)
    loop, bridge = json.loads(ours.read_text()), json.loads(theirs.read_text())["egos"][0]
    o, b = loop["outcome"], bridge["outcome"]
    assert (o["result"], o.get("with")) == CASES[case]
    assert o["result"] == b["result"]
    if o["result"] == "collision":
        assert o["t"] == pytest.approx(b["t"], abs=1e-9)
        assert b["with"].startswith(o["with"]), (o, b)
        assert o["driver_zone"] == b["driver_zone"]
    assert loop["engaged_at"] == bridge["engaged_at"]
    same = 0
    for mine, its in zip(loop["samples"], bridge["samples"]):
        if its["mode"] != "ecam":
            break
        assert mine["mode"] == "ecam" and mine["t"] == pytest.approx(its["t"], abs=1e-12)
        assert mine["state"] == pytest.approx(its["state"], abs=1e-9), mine["t"]
        assert mine["u"] == pytest.approx(its["u"], abs=1e-9), mine["t"]
        same += 1
    assert same >= 8, f"only {same} engaged steps compared"
