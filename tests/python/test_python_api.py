"""The Python package ``ecam`` (tools/python): scenarios, the controller for one and two egos,
closed-loop runs equal to ``ecam run``'s, errors with the CLI's messages, and the GIL released
during solves and runs."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

ecam = pytest.importorskip("ecam")

ROOT = Path(__file__).resolve().parents[2]
CASE_II = ROOT / "networks" / "highway-2lane" / "case-ii.toml"
SCENARIO_3 = ROOT / "networks" / "highway-2lane" / "scenario-3.toml"


@pytest.fixture(scope="module")
def ecam_cli() -> str:
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "ecam-cli", "--bin", "ecam"], cwd=ROOT, check=True)
    return str(ROOT / "target" / "release" / "ecam")


def cli_error(cli: str, *args: str) -> str:
    """The message of ``ecam ARGS`` failing (its stderr without ``error: ``)."""
    r = subprocess.run([cli, *args], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode != 0, r.stdout
    return r.stderr.strip().removeprefix("error: ")


def controller_of(case, **kw):
    return ecam.Controller(model=case.model, settings=json.loads(case.settings_json()), road=case.road,
                           body=case.body, **kw)


def test_scenario_cases_and_overrides():
    s = ecam.Scenario.load(SCENARIO_3)
    cases = s.cases()
    assert len(s) == len(cases) == 24
    assert [c.index for c in cases] == list(range(24))
    assert dict(cases[3].params)["ego.state.3"] == pytest.approx(20.1168)
    longer = s.with_(mpc__horizon=30)
    assert json.loads(longer.cases()[0].settings_json())["horizon"] == 30
    assert json.loads(cases[0].settings_json())["horizon"] == 20
    off = cases[0].with_(protection="off", model="bicycle")
    assert off.protection == "off" and off.model.kind == "bicycle" and len(off.ego_state) == 6
    assert ecam.Road.from_toml(CASE_II.parent / "road.toml").to_toml() == cases[0].road.to_toml()


def without_times(doc):
    """A run document without its measured solve times, wall and CPU (the rest is deterministic)."""
    if isinstance(doc, dict):
        return {k: without_times(v) for k, v in doc.items()
                if k not in ("solve_time", "solve_times", "cpu_time", "solve_cpu_time")}
    if isinstance(doc, list):
        return [without_times(v) for v in doc]
    return doc


def test_run_equals_the_cli(ecam_cli, tmp_path):
    case = ecam.Scenario.load(SCENARIO_3).cases()[5]
    r = ecam.run(case)
    out = tmp_path / "run.json"
    cli = subprocess.run([ecam_cli, "run", str(SCENARIO_3), "--case", "5", "--json", str(out)], cwd=ROOT,
                         check=True, capture_output=True, text=True)
    doc = json.loads(out.read_text())
    assert without_times(json.loads(r.to_json())) == without_times(doc)
    assert r.summary in cli.stdout
    steps = doc["samples"]
    assert r.states.shape == (len(steps), 4) and r.inputs.shape == (len(steps), 2)
    np.testing.assert_array_equal(r.states, [s["ego"] for s in steps])
    np.testing.assert_array_equal(r.inputs, [s["u"] for s in steps])
    assert r.success == (doc["outcome"]["result"] == "success")


def test_a_cooperative_case_runs_its_egos_as_the_cli_does(ecam_cli, tmp_path):
    case_iv = ROOT / "networks" / "highway-2lane" / "case-iv.toml"
    case = ecam.Scenario.load(case_iv).cases()[0]
    assert case.cooperative == [1]
    r = ecam.run(case)
    assert isinstance(r, ecam.CoopResult) and r.ego_sources == [None, 1]
    out = tmp_path / "coop.json"
    cli = subprocess.run([ecam_cli, "run", str(case_iv), "--json", str(out)], cwd=ROOT, check=True,
                         capture_output=True, text=True)
    doc = json.loads(out.read_text())
    assert without_times(json.loads(r.to_json())) == without_times(doc)
    assert all(s in cli.stdout for s in r.summaries)
    # paper Case IV: the two cooperating egos avoid the collision the ego alone cannot
    assert r.success
    steps = len(doc["samples"])
    assert r.states.shape == (2, steps, 4) and r.inputs.shape == (2, steps, 2)
    np.testing.assert_array_equal(r.states[1], [s["egos"][1] for s in doc["samples"]])
    alone = ecam.run(case, cooperative=False)
    assert isinstance(alone, ecam.Result) and alone.outcome["result"] == "collision"
    assert alone.replay.endswith("--no-cooperative")
    single = subprocess.run([ecam_cli, "run", str(case_iv), "--no-cooperative"], cwd=ROOT, check=True,
                            capture_output=True, text=True)
    assert alone.summary in single.stdout
    # a run that ends at t = 0 (the ego starts on the still car) has no step, and K rows
    (tmp_path / "road.toml").write_text((case_iv.parent / "road.toml").read_text())
    start = tmp_path / "start-on-it.toml"
    start.write_text(case_iv.read_text().replace("state = [4.0, 5.4, 0.0, 30.0]", "state = [19.0, 5.4, 0.0, 30.0]"))
    r0 = ecam.run(ecam.Scenario.load(start).cases()[0])
    assert r0.states.shape == (2, 0, 4) and r0.inputs.shape == (2, 0, 2) and not r0.success
    assert r0.obstacles.shape == (0, 1, 4) and r0.ego_distances.shape == (0, 1)
    # and the ego alone: no step, the arrays keep their trailing axes
    a0 = ecam.run(ecam.Scenario.load(start).cases()[0], cooperative=False)
    assert a0.states.shape == (0, 4) and a0.inputs.shape == (0, 2) and a0.obstacles.shape == (0, 2, 4)


def test_a_campaign_of_ones_own_files():
    mine = ROOT / "networks" / "two-lane-two-way" / "case-wrong-way.toml"
    doc = ecam.campaign(ecam.Plan(files=(str(mine),), models=("unicycle",), protections=("on",), jobs=1))
    assert doc["files"] == [str(mine)]
    assert [(c["scenario"], c["case"]) for c in doc["cases"]] == [(1, 0)]
    assert doc["cases"][0]["replay"].startswith(f"ecam run {mine}")
    with pytest.raises(ecam.EcamError, match="not with scenarios"):
        ecam.Plan(files=(str(mine),), scenarios=(1,)).native()
    # a plan and fields beside it: refused, not the fields dropped
    with pytest.raises(ecam.EcamError, match="not both"):
        ecam.campaign(ecam.Plan(files=(str(mine),)), sample=10)


def test_a_cooperative_study_of_case_iv():
    iv = str(ROOT / "networks" / "highway-2lane" / "case-iv.toml")
    plan = ecam.Plan(files=(iv,), models=("unicycle",), protections=("on",), jobs=1)
    both = ecam.campaign(plan)["cases"][0]
    # the two egos of Case IV avoid the still car; each ego's record is there
    assert both["success"] and [e["source"] for e in both["egos"]] == [None, 1], both
    alone = ecam.campaign(dataclasses.replace(plan, cooperative=False))["cases"][0]
    assert "egos" not in alone and not alone["success"], alone
    assert alone["replay"].endswith("--no-cooperative")
    # the bound searches both egos' inputs (each ego's first moves continued by the cooperative
    # MPC), the ego alone's on request: together they avoid what the ego alone cannot
    case = ecam.Scenario.load(iv).cases()[0]
    both = ecam.bound(case, random=10, first_moves=True)
    assert both["avoidable"] and len(both["plan"]["others"]) == 1, both
    alone = ecam.bound(case, random=10, cooperative=False)
    assert not alone["avoidable"] and "others" not in (alone["protecting"] or {}), alone


def test_road_from_a_sumo_net():
    net = CASE_II.parent / "highway-2lane.net.xml"
    whole = ecam.Road.from_net(net)
    near = ecam.Road.from_net(net, points=[[0.0, 3.6]], radius=30.0)
    assert len(whole) > 0 and 0 < len(near) <= len(whole)
    with pytest.raises(ecam.EcamError, match="no-such.net.xml"):
        ecam.Road.from_net(CASE_II.parent / "no-such.net.xml")


def test_bound():
    case = ecam.Scenario.load(CASE_II).cases()[0]
    b = ecam.bound(case, random=20)
    assert b["tried"] > 20 and b["avoidable"] == (b["plan"] is not None)
    assert (b["protectable"] is None) == b["avoidable"]
    # by the strict rule a plan found runs to sim.strict_until (3 s) without contact
    s8 = ecam.Scenario.load(ROOT / "networks" / "two-lane-two-way" / "scenario-8.toml").cases()[0]
    s = ecam.bound(s8, random=20, strict=True)
    assert s["avoidable"] and s["plan"]["t_end"] >= 3.0 - 1e-9, s
    assert ecam.bound(case, random=20, strict=True)["avoidable"] is False
    # scenario 8 case 11, bicycle: avoidable only after another first move than the MPC's
    s811 = ecam.Scenario.load(ROOT / "networks" / "two-lane-two-way" / "scenario-8.toml").cases()[11]
    s811 = s811.with_(model="bicycle")
    assert ecam.bound(s811, random=20, strict=True)["avoidable"] is False
    f = ecam.bound(s811, random=20, strict=True, first_moves=True)
    assert f["avoidable"] and f["plan"]["t_end"] >= 3.0 - 1e-9, f


def test_one_ego_controller_step_is_the_closed_loops_first_step():
    case = ecam.Scenario.load(CASE_II).cases()[0]
    out = controller_of(case).step(case.ego_state, case.obstacles)
    n = json.loads(case.settings_json())["horizon"]
    assert out.u.shape == (2,) and out.plan.shape == (n, 2) and out.predicted_states.shape == (n + 1, 4)
    np.testing.assert_array_equal(out.u, out.plan[0])
    np.testing.assert_array_equal(out.predicted_states[0], case.ego_state)
    assert out.mode in ("avoid", "mitigate") and isinstance(out.status, str)
    assert np.isfinite([out.cost, out.energy, out.energy_next, out.solve_time]).all() and out.solve_time > 0
    assert out.cpu_time is not None and 0 < out.cpu_time <= out.solve_time + 1e-3
    assert out.contact is None or {"t", "driver_zone"} <= set(out.contact)
    np.testing.assert_array_equal(out.u, ecam.run(case).inputs[0])


def test_two_egos_controller():
    case = ecam.Scenario.load(CASE_II).cases()[0]
    ctrl = controller_of(case, egos=2)
    follower = [case.ego_state[0] - 30.0, case.ego_state[1], 0.0, 25.0]
    out = ctrl.step([case.ego_state, follower], case.obstacles)
    n = json.loads(case.settings_json())["horizon"]
    assert out.u.shape == (2, 2) and out.plan.shape == (2, n, 2) and out.predicted_states.shape == (2, n + 1, 4)
    assert out.next_state.shape == (2, 4)
    assert len(out.mode) == 2 and set(out.mode) <= {"avoid", "mitigate"} and len(out.contact) == 2
    np.testing.assert_array_equal(out.u, out.plan[:, 0])
    with pytest.raises(ecam.EcamError, match="1 ego states given|ego"):
        ctrl.step([case.ego_state], case.obstacles)


def test_bad_input_raises_the_clis_messages(ecam_cli, tmp_path):
    missing = ROOT / "networks" / "no-such-file.toml"
    with pytest.raises(ecam.EcamError) as e:
        ecam.Scenario.load(missing)
    assert str(e.value) == cli_error(ecam_cli, "run", str(missing))
    bad = tmp_path / "case.toml"
    bad.write_text(CASE_II.read_text().replace("horizon = 20", "horizon = 0"))
    (tmp_path / "road.toml").write_text((CASE_II.parent / "road.toml").read_text())
    with pytest.raises(ecam.EcamError) as e:
        ecam.Scenario.load(bad)
    assert str(e.value) == cli_error(ecam_cli, "run", str(bad))
    assert "horizon" in str(e.value) and str(bad) in str(e.value)
    with pytest.raises(ecam.EcamError, match="horizon"):
        ecam.Settings(horizon=0)
    with pytest.raises(ecam.EcamError, match="settings"):
        ecam.Controller(settings={"no_such_field": 1})
    # a bad settings value is named by its path in the dict, with no position in JSON the
    # caller never wrote
    with pytest.raises(ecam.EcamError) as e:
        ecam.Controller(settings={"mitigation": {"trigger": "soon"}})
    assert str(e.value).startswith("settings.mitigation.trigger: invalid type"), str(e.value)
    assert "line" not in str(e.value) and "column" not in str(e.value), str(e.value)
    with pytest.raises(ecam.EcamError, match="model"):
        ecam.Controller(model="tricycle")
    with pytest.raises(ecam.EcamError, match="egos = 0"):
        ecam.Controller(egos=0)
    with pytest.raises(ecam.EcamError, match="expected"):
        ecam.Controller().step([0, 0, 0, 20], [[1, 2, 3]])
    with pytest.raises(ecam.EcamError, match="protection"):
        ecam.Scenario.load(CASE_II).cases()[0].with_(protection="maybe")
    with pytest.raises(ecam.EcamError, match="sample"):
        ecam.Plan(networks=str(ROOT / "networks"), sample=0).native()
    # the plant and the obstacles' motion for loops of one's own: a time span is finite, >= 0
    model = ecam.Model("unicycle")
    for t in (float("nan"), -1.0):
        with pytest.raises(ecam.EcamError, match="t = "):
            model.rk4([0, 0, 0, 10], [0, 0], t)
    with pytest.raises(ecam.EcamError, match="u\\[1\\]"):
        model.rk4([0, 0, 0, 10], [0, float("inf")], 0.1)
    assert model.rk4([0, 0, 0, 10], [0, 0], 0.1) == pytest.approx([1.0, 0, 0, 10])
    with pytest.raises(ecam.EcamError, match="dt = "):
        ecam.Obstacle([0, 0, 0, 10]).advance(float("nan"))


def test_the_collision_check_and_the_overlap_test_refuse_what_is_not_finite():
    """A NaN pose fails every separating-axis test, which read as a collision (and a NaN corner as
    an overlap): the state and the corners must be finite, as ``Controller.step`` checks them."""
    nan = float("nan")
    with pytest.raises(ecam.EcamError) as e:
        ecam.check_collision([nan, 0, 0, 10], [ecam.Obstacle([0, 0, 0, 0])])
    assert str(e.value) == "state component 0 (X) is NaN: must be finite"
    with pytest.raises(ecam.EcamError, match=r"^state component 2 \(ψ\) is inf: must be finite$"):
        ecam.check_collision([0, 0, float("inf"), 10], [ecam.Obstacle([50, 0, 0, 0])])
    with pytest.raises(ecam.EcamError, match=r"^state component 3 is NaN: must be finite$"):
        ecam.check_collision([0, 0, 0, nan], [ecam.Obstacle([50, 0, 0, 0])])
    with pytest.raises(ecam.EcamError, match="must be finite"):
        ecam.Controller().step([nan, 0, 0, 10], [])
    assert ecam.check_collision([0, 0, 0, 10], [ecam.Obstacle([50, 0, 0, 0])]) is None
    assert ecam.check_collision([0, 0, 0, 10], [ecam.Obstacle([0, 0, 0, 0])])["with"] == "obstacle"
    square = [[0, 0], [1, 0], [1, 1], [0, 1]]
    far = [[5, 5], [6, 5], [6, 6], [5, 6]]
    assert not ecam.overlaps(square, far) and ecam.overlaps(square, square)
    with pytest.raises(ecam.EcamError, match=r"^b\[2\] = \[NaN, 6\.0\]: the corners must be finite$"):
        ecam.overlaps(square, [[5, 5], [6, 5], [nan, 6], [5, 6]])
    with pytest.raises(ecam.EcamError, match=r"^a\[0\] = \[-inf, 0\.0\]"):
        ecam.overlaps([[float("-inf"), 0]] + square[1:], far)


def test_records_merged_into_a_campaign_are_the_plans_runs_each_once(tmp_path):
    """Records made elsewhere (a stream) are each one of the plan's runs, given once: a second
    record of a run or one the plan does not run is refused, not counted; runs without a record
    mark the campaign as interrupted (its counts are of part of the plan), a sweep row and the
    Monte Carlo JSON's grid need them all."""
    short = (("sim.t_max", 0.4), ("sim.strict_until", 0.4))
    plan = ecam.Plan(networks=str(ROOT / "networks"), scenarios=(4,), models=("unicycle",), protections=("on",),
                     overrides=short).native()
    runner = ecam.Runner(plan)
    assert len(runner) == 24
    grid = [runner.run(i) for i in range(24)]
    a, b = grid[0], grid[1]
    twice = r"record 1 \(unicycle model, protection on, scenario 4, case 0\): is given twice \(record 0 is the same run\)"
    for write in (lambda lines: ecam._ecam.campaign_json(plan, lines, 0.0),
                  lambda lines: ecam._ecam.write_campaign(plan, lines, 0.0, json=str(tmp_path / "c.json"))):
        with pytest.raises(ecam.EcamError, match=twice):
            write([a, a, b])
        for field, value in (("model", "bicycle"), ("protection", "off"), ("scenario", 2), ("case", 24)):
            other = json.dumps(dict(json.loads(b), **{field: value}))
            with pytest.raises(ecam.EcamError, match=r"^record 1 \(.*\): is not one of the plan's 24 runs \(models "
                                                     r"unicycle, protection on, scenarios 4\)"):
                write([a, other])
    assert not (tmp_path / "c.json").exists()
    # the report of the records plots case 0 of the scenario, run again here
    report = tmp_path / "report"
    ecam._ecam.write_campaign(plan, grid, 0.0, report=str(report))
    assert (report / "scenario-4.png").stat().st_size > 0
    assert "![scenario 4](scenario-4.png)" in (report / "report.md").read_text()
    part = json.loads(ecam._ecam.campaign_json(plan, [b, a], 0.0))
    assert part["interrupted"] == {"signal": "missing records", "not_run": 22}, part.get("interrupted")
    assert part["runs"][0]["cases"] == 2
    whole = json.loads(ecam._ecam.campaign_json(plan, grid[::-1], 0.0))
    assert "interrupted" not in whole and whole["runs"][0]["cases"] == 24
    with pytest.raises(ecam.EcamError, match="^q = 3: 22 of the 24 runs have no record: a sweep row is of every run"):
        ecam._ecam.sweep_row(plan, 3.0, [a, b])
    with pytest.raises(ecam.EcamError, match=r"^q = 3: record 1 \(.*\): is given twice"):
        ecam._ecam.sweep_row(plan, 3.0, [a, a])
    assert json.loads(ecam._ecam.sweep_row(plan, 3.0, grid))["cases"] == 24
    sampled = ecam.Plan(networks=str(ROOT / "networks"), scenarios=(4,), models=("unicycle",), protections=("on",),
                        overrides=short, sample=2, seed=1).native()
    s = [ecam.Runner(sampled).run(i) for i in range(2)]
    with pytest.raises(ecam.EcamError, match="^grid: 22 of the 24 grid runs have no record"):
        ecam._ecam.write_monte_carlo(sampled, s, [a, b])
    with pytest.raises(ecam.EcamError, match=r"^grid record 24 \(.*case 0\): is given twice \(record 0 is"):
        ecam._ecam.write_monte_carlo(sampled, s, grid + [a])
    with pytest.raises(ecam.EcamError, match=r"^record 2 \(.*case 0\): is given twice"):
        ecam._ecam.write_monte_carlo(sampled, s + s[:1], grid)
    mc = tmp_path / "mc.json"
    ecam._ecam.write_monte_carlo(sampled, s[1:], grid, json=str(mc))
    assert json.loads(mc.read_text())["interrupted"] == {"signal": "missing records", "not_run": 1}


def test_solves_release_the_gil():
    """While one thread is inside a solve or a run, another runs Python. The other thread
    counts (and yields the GIL at once); with the switch interval longer than the whole check,
    a held GIL would let it run no bytecode at all between two reads of its counter around a
    call, so a count that grows across the calls shows the GIL released. Then threads solving at
    once get what one gets alone."""
    case = ecam.Scenario.load(SCENARIO_3).cases()[0]
    ctrl = controller_of(case)
    counter, go, stop = [0], threading.Event(), threading.Event()

    def spin():
        go.wait()
        while not stop.is_set():
            counter[0] += 1
            time.sleep(0)  # hand the GIL back: the main thread never waits for a forced switch

    def counted_during(call, times: int) -> int:
        grown = 0
        for _ in range(times):
            before = counter[0]
            call()
            grown += counter[0] - before
        return grown

    def cold_step():
        ctrl.reset()
        ctrl.step(case.ego_state, case.obstacles)

    old = sys.getswitchinterval()
    sys.setswitchinterval(5.0)
    spinner = threading.Thread(target=spin)
    spinner.start()
    try:
        go.set()
        during_run = counted_during(case.run_json, 3)
        during_step = counted_during(cold_step, 20)
    finally:
        stop.set()
        spinner.join()
        sys.setswitchinterval(old)
    assert during_run > 0 and during_step > 0, (during_run, during_step)

    cases = ecam.Scenario.load(SCENARIO_3).cases()[:6]
    alone = [ecam.run(c).to_json() for c in cases]
    together: dict = {}
    threads = [threading.Thread(target=lambda k: together.update({k: ecam.run(cases[k]).to_json()}), args=(k,))
               for k in range(len(cases))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    same = [without_times(json.loads(together[k])) == without_times(json.loads(a)) for k, a in enumerate(alone)]
    assert all(same), same


def test_ctrl_c_stops_a_campaign_and_keeps_what_ran(tmp_path):
    """Ctrl-C (SIGINT) during ``ecam.campaign``: no new run starts, the JSON of the runs that
    ended is written with ``interrupted``, and ``KeyboardInterrupt`` reaches the caller within
    seconds, not at the end of the study's 768 runs."""
    out = tmp_path / "c.json"
    script = f"""
import os, signal, threading, time, ecam
threading.Timer(2.0, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
t0 = time.monotonic()
try:
    ecam.campaign(ecam.Plan(networks={str(ROOT / "networks")!r}, jobs=1), json_path={str(out)!r})
    print("ended")
except KeyboardInterrupt:
    print("interrupted after", time.monotonic() - t0)
"""
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    words = r.stdout.split()
    assert words[:2] == ["interrupted", "after"], r.stdout
    assert float(words[2]) < 15.0, r.stdout
    c = json.loads(out.read_text())
    ran, not_run = len(c["cases"]), c["interrupted"]["not_run"]
    assert c["interrupted"]["signal"] == "SIGINT"
    assert ran > 0 and not_run > 0 and ran + not_run == 768, (ran, not_run)
