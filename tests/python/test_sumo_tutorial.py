"""docs/sumo-own-network.md: its five commands, run verbatim in a fresh folder, give a red-light
runner on a netgenerate grid that ecam's ego survives (and that hits the ego without ecam)."""

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import REPO_ROOT

DOC = REPO_ROOT / "docs" / "sumo-own-network.md"


def tutorial_commands() -> str:
    text = DOC.read_text(encoding="utf-8")
    m = re.search(r"<!-- tutorial:[^>]*-->\s*```sh\n(.*?)```", text, re.S)
    assert m, "the tutorial's command block is missing"
    return m.group(1)


def binaries() -> Path:
    """The folder with both ecam and ecam-sumo (the debug build of `cargo test`, or a release)."""
    for kind in ("debug", "release"):
        d = REPO_ROOT / "target" / kind
        if (d / "ecam").exists() and (d / "ecam-sumo").exists():
            return d
    pytest.fail("build ecam and ecam-sumo first (cargo build -p ecam-cli -p ecam-sumo)")


def test_the_tutorial_runs_as_written(tmp_path):
    import sumo

    block = tutorial_commands()
    assert block.count("\nEOF\n") == 1 and block.strip().endswith("--json red-light.json")
    home = Path(sumo.SUMO_HOME)
    env = dict(os.environ)
    env["SUMO_HOME"] = str(home)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), str(binaries()), str(home / "bin"), env.get("PATH", "")])
    t0 = time.monotonic()
    r = subprocess.run(["bash", "-euo", "pipefail", "-c", block], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    wall = time.monotonic() - t0
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    report = json.loads((tmp_path / "red-light.json").read_text())
    ego = next(e for e in report["egos"] if e["id"] == "ego")
    assert ego["outcome"]["result"] == "success", ego["outcome"]
    assert ego["engaged_at"] is not None
    # never handed back inside a junction (an internal lane, ":..."): the hand-back waits there
    assert all(not r["lane"].startswith(":") for r in ego["releases"]), ego["releases"]
    assert any(e["vehicle"] == "runner" and "triggered" in e["what"] for e in report["events"])
    assert any("road derived from the network" in n for n in report["notes"]), report["notes"]
    # the same without ecam: the runner hits the ego (the experiment measures what it claims)
    u = subprocess.run(["ecam", "sumo", "red-light.toml", "--uncontrolled", "--json", "plain.json"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert u.returncode == 0, u.stderr[-3000:]
    plain = json.loads((tmp_path / "plain.json").read_text())
    o = next(e for e in plain["egos"] if e["id"] == "ego")["outcome"]
    assert o["result"] == "collision" and o["with"] == "runner", o
    print(f"tutorial: five commands in {wall:.1f} s")
