"""The Monte Carlo study on a Ray cluster (head plus one worker node, on the loopback address
127.0.0.2, started and always stopped here): 2000 sampled cases, one worker process killed
midway, and the Monte Carlo JSON byte-identical to the local run's; then ``--resume`` on the
finished JSON Lines file runs nothing and writes the same JSON again."""

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

ecam = pytest.importorskip("ecam")
pytest.importorskip("ray")

ROOT = Path(__file__).resolve().parents[2]
# Ray maps 127.0.0.1 to the machine's outward address; any other 127/8 address stays loopback
IP = "127.0.0.2"
RAY = str(Path(sys.executable).with_name("ray"))
# 250 per scenario x 8 scenarios, unicycle, protection on: 2000 sampled runs (+ the 192 grid runs)
FLAGS = ["--sample", "250", "--seed", "11", "--model", "unicycle", "--protection", "on"]
PLAN = ecam.Plan(networks=str(ROOT / "networks"), models=("unicycle",), protections=("on",), sample=250, seed=11)


def free_port() -> int:
    with socket.socket() as s:
        s.bind((IP, 0))
        return s.getsockname()[1]


# Ray 2.61 starts every cluster with token authentication: the head, the worker node, the
# driver and `ray status` share this test's own token (in the environment, so that nothing is
# written to ~/.ray), whatever the installed Ray's default
ENV = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", RAY_AUTH_MODE="token", RAY_AUTH_TOKEN=secrets.token_hex(32))


def ray_status_nodes(address: str) -> int:
    r = subprocess.run([RAY, "status", "--address", address], capture_output=True, text=True, timeout=60, env=ENV)
    return r.stdout.count(" node_") if r.returncode == 0 else 0


def wait_for(what: str, test, timeout: float, poll: float = 0.5) -> None:
    t0 = time.monotonic()
    while not test():
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(poll)


def session_pids(sid: int, pattern: str):
    """The processes of session ``sid`` (a ``ray start`` and all it started: Ray's worker
    processes have process groups of their own) whose command line matches ``pattern``."""
    r = subprocess.run(["pgrep", "-s", str(sid), "-f", pattern], capture_output=True, text=True)
    return [int(p) for p in r.stdout.split()]


def stop(procs) -> None:
    """End the cluster's processes: each `ray start --block` and its children, by session."""
    for p in procs:
        try:
            os.killpg(p.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
    for p in procs:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=20)
    # children left behind by a killed parent: killed until none is left (a SIGKILLed process
    # is listed until it is reaped, and a dying raylet may still start one)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        left = [pid for p in procs for pid in session_pids(p.pid, ".")]
        if not left:
            return
        for pid in left:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        time.sleep(0.2)


def test_monte_carlo_on_ray_equals_the_local_run_despite_a_lost_worker(tmp_path):
    local = tmp_path / "local.json"
    ecam.campaign(PLAN, json_path=str(local))
    env = ENV
    port, client = free_port(), free_port()
    address = f"{IP}:{port}"
    common = ["--node-ip-address", IP, "--num-cpus", "1", "--disable-usage-stats", "--block"]
    procs, driver, temp = [], None, tempfile.mkdtemp(prefix="ray-", dir="/tmp")
    try:
        log = open(tmp_path / "ray-start.log", "w")
        start = dict(stdout=log, stderr=subprocess.STDOUT, start_new_session=True, env=env)
        # a short temp dir: Ray's socket paths must fit in 107 characters
        procs.append(subprocess.Popen([RAY, "start", "--head", "--port", str(port), "--include-dashboard", "false",
                                       "--dashboard-host", IP, "--ray-client-server-port", str(client),
                                       "--temp-dir", temp] + common, **start))
        wait_for("the head node", lambda: ray_status_nodes(address) >= 1 or procs[0].poll() is not None, 90)
        assert procs[0].poll() is None, (tmp_path / "ray-start.log").read_text()
        procs.append(subprocess.Popen([RAY, "start", "--address", address, "--temp-dir", temp] + common, **start))
        wait_for("the worker node", lambda: ray_status_nodes(address) >= 2, 90)
        jsonl, ray_json = tmp_path / "runs.jsonl", tmp_path / "ray.json"
        cmd = [sys.executable, "-m", "ecam.distributed", "campaign", "--address", address, "--networks",
               str(ROOT / "networks"), "--jsonl", str(jsonl), "--json", str(ray_json), "--batch", "8", "--quiet"] + FLAGS
        driver = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        # midway, a worker process of the worker node dies (SIGKILL): Ray re-runs its task
        lines = lambda: sum(1 for _ in open(jsonl)) if jsonl.exists() else 0  # noqa: E731
        wait_for("a third of the runs", lambda: lines() > 700 or driver.poll() is not None, 240)
        # a worker process is titled ray::run_study_units only while it runs a task (ray::IDLE
        # between two): looked for until one is seen, while the driver still runs
        victims = []

        def running_task() -> bool:
            victims[:] = session_pids(procs[1].pid, "ray::run_study_units")
            return bool(victims) or driver.poll() is not None

        wait_for("a task on the worker node", running_task, 60, poll=0.02)
        assert victims, f"no worker process of the worker node ran a task before the driver ended ({lines()} lines)"
        os.kill(victims[0], signal.SIGKILL)
        at_kill = lines()
        out, _ = driver.communicate(timeout=300)
        assert driver.returncode == 0, out
        assert at_kill < 2193, f"the kill came after the end ({at_kill} lines)"
        assert ray_json.read_bytes() == local.read_bytes()
        records = [ln for ln in jsonl.read_text().splitlines()[1:]]
        assert len(records) == 2000 + 192 and len(set(r.split(',"record"')[0] for r in records)) == 2192
        # --resume with every run done: nothing runs, the same JSON
        again = tmp_path / "again.json"
        r = subprocess.run(cmd[:cmd.index("--json") + 1] + [str(again)] + cmd[cmd.index("--json") + 2:] + ["--resume"],
                           cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stdout + r.stderr
        assert again.read_bytes() == local.read_bytes()
    finally:
        if driver is not None and driver.poll() is None:
            driver.kill()
            driver.wait(timeout=20)
        stop(procs)
        shutil.rmtree(temp, ignore_errors=True)
    for p in procs:
        assert not session_pids(p.pid, "."), "a Ray process outlived the test"


def test_the_driver_keeps_records_as_one_line_json_text_and_resumes_them(tmp_path):
    """The driver's stream holds each record as JSON text (not parsed), writes it on one line
    even when the worker's text spans several, and ``--resume`` reads the same values back."""
    from ecam.distributed import Stream

    path = str(tmp_path / "runs.jsonl")
    header = {"study": "test"}
    s = Stream(path, header, resume=False)
    pretty = '{\n  "success": true,\n  "note": "a\\nb",\n  "t_end": 0.30500000000000005\n}'
    s.add([("grid:0", '{"success":false,"t_end":1e-05}'), ("grid:1", pretty)])
    s.close()
    assert all(isinstance(v, str) for v in s.done.values())
    lines = open(path).read().splitlines()
    assert len(lines) == 3, lines
    again = Stream(path, header, resume=True)
    again.close()
    assert set(again.done) == {"grid:0", "grid:1"}
    for k in again.done:
        assert json.loads(again.done[k]) == json.loads(s.done[k])
    assert json.loads(again.done["grid:1"])["note"] == "a\nb"
    with pytest.raises(ecam.EcamError):
        Stream(path, header, resume=False)


def test_resume_keeps_every_whole_line_whatever_the_crash_cut(tmp_path):
    """A crash may cut the file just before a line's newline, or leave half a line; blank lines
    may stand between records. ``--resume`` keeps every whole record, and what it appends
    starts a line of its own, resume after resume."""
    from ecam.distributed import Stream

    path = tmp_path / "runs.jsonl"
    header = {"study": "test"}
    s = Stream(str(path), header, resume=False)
    s.add([("grid:0", '{"i":0}'), ("grid:1", '{"i":1}')])
    s.close()
    whole = path.read_bytes()
    for damaged in (whole[:-1], whole + b'{"key":"grid:2","rec', whole.replace(b"\n", b"\n\n", 1)):
        path.write_bytes(damaged)
        for i in range(2, 5):
            again = Stream(str(path), header, resume=True)
            assert set(again.done) == {f"grid:{j}" for j in range(i)}, (damaged, path.read_bytes())
            again.add([(f"grid:{i}", '{"i":%d}' % i)])
            again.close()
        assert b"\x00" not in path.read_bytes()


def test_the_sumo_study_checks_its_json_before_any_run(tmp_path):
    """``sumo --json`` naming an input (here an experiment file, through a link) or a directory is
    refused before anything runs; a new file in a new folder is fine."""
    from ecam.distributed import check_sumo_json

    experiment = tmp_path / "sumo-1.toml"
    experiment.write_text("")
    (tmp_path / "link.toml").symlink_to(experiment)
    inputs = [str(experiment), str(tmp_path / "runs.jsonl")]
    with pytest.raises(ecam.EcamError, match="is an input"):
        check_sumo_json(str(tmp_path / "link.toml"), inputs)
    with pytest.raises(ecam.EcamError, match="is a directory"):
        check_sumo_json(str(tmp_path), inputs)
    check_sumo_json(str(tmp_path / "new" / "sumo.json"), inputs)


def test_resume_refuses_a_file_of_other_inputs_or_another_build(tmp_path):
    """A study's JSON Lines header holds the fingerprints of its scenario and road files and
    of the native module: ``--resume`` after one of them changed is refused, naming the file
    (the records would mix two studies); the same study resumes."""
    from ecam.distributed import Stream, study_header

    scenario = tmp_path / "mine.toml"
    road = tmp_path / "road.toml"
    road.write_text((ROOT / "networks/two-lane-two-way/road.toml").read_text())
    text = ("name = \"Oncoming\"\nroad = \"road.toml\"\n[ego]\nstate = [0.0, 1.8, 0.0, 20.0]\n"
            "[[obstacle]]\nstate = [40.0, 5.4, 3.141592653589793, 15.0]\ninputs = [0.3, 0.0]\n")
    scenario.write_text(text)
    plan = ecam.Plan(networks=str(ROOT / "networks"), files=(str(scenario),), models=("unicycle",))
    header = study_header("campaign", plan.native(), plan=repr(plan))
    assert set(header["inputs"]) == {str(scenario), str(road)}, header
    path = str(tmp_path / "runs.jsonl")
    s = Stream(path, header, resume=False)
    s.add([("grid:0", '{"success":true}')])
    s.close()
    again = Stream(path, study_header("campaign", plan.native(), plan=repr(plan)), resume=True)
    again.close()
    assert set(again.done) == {"grid:0"}
    scenario.write_text(text.replace("20.0]", "21.0]"))
    with pytest.raises(ecam.EcamError, match=r"its inputs differ from this study's \(.*mine\.toml changed"):
        Stream(path, study_header("campaign", plan.native(), plan=repr(plan)), resume=True)
    other_build = dict(header, build="0" * 16)
    with pytest.raises(ecam.EcamError, match="written by another build of ecam; run it into a new --jsonl file"):
        Stream(path, other_build, resume=True)
    # a file written before the headers held fingerprints: told so, not dumped
    old_header = {k: v for k, v in header.items() if k not in ("inputs", "build")}
    older = str(tmp_path / "older.jsonl")
    Stream(older, old_header, resume=False).close()
    with pytest.raises(ecam.EcamError, match="written before studies recorded their build; it was written before "
                                             "studies recorded their inputs; run it into a new --jsonl file"):
        Stream(older, header, resume=True)


# the driver's flags and checks, before any cluster: `connect` is replaced by one that fails the
# test (or refuses), so that none of these tests joins or starts a cluster
SMALL = ["--networks", str(ROOT / "networks"), "--scenarios", "4", "--model", "unicycle", "--quiet"]


def no_cluster(*args, **kwargs):
    raise AssertionError("joined a Ray cluster: the run was not refused before")


@pytest.mark.parametrize("study", ["campaign", "sweep"])
def test_the_jsonl_file_is_checked_with_the_outputs_before_any_run(study, tmp_path, monkeypatch, capsys):
    """``--jsonl`` equal to ``--json`` (the final JSON would overwrite the records), inside
    ``--report`` (the report replaces its directory, deleting them) or an input of the study is
    refused, naming the flag, the file and why, before a file is written or a cluster joined."""
    from ecam import distributed

    monkeypatch.setattr(distributed, "connect", no_cluster)
    same, report = tmp_path / "study.json", tmp_path / "report"
    scenario = ROOT / "networks" / "highway-3lane" / "scenario-4.toml"
    before = scenario.read_bytes()
    refused = [
        (["--jsonl", str(same), "--json", str(same)], f"--jsonl {same}: is also --json {same}, which the study's JSON "
                                                      "overwrites at the end"),
        (["--jsonl", str(report / "runs.jsonl"), "--report", str(report)],
         f"--jsonl {report / 'runs.jsonl'}: is inside --report {report}, which the report replaces as a whole"),
        (["--jsonl", str(scenario)], f"--jsonl {scenario}: is an input of this command"),
    ]
    for flags, why in refused:
        assert distributed.main([study, "--address", "local"] + SMALL + flags) == 2, flags
        err = capsys.readouterr().err
        assert err.startswith(f"error: {why}"), err
    assert not same.exists() and not report.exists()
    assert scenario.read_bytes() == before


@pytest.mark.parametrize("flag,value,why", [
    ("--batch", "-1", "-1: must be >= 1"), ("--batch", "0", "0: must be >= 1"), ("--batch", "x", "'x': expected a whole"),
    ("--in-flight", "-1", "-1: must be >= 1"), ("--num-cpus", "0", "0: must be >= 1"),
    ("--sample", "-1", "-1: must be >= 1"), ("--seed", "-1", "-1: must be in [0, 2^64)"),
    ("--seed", str(2 ** 64), f"{2 ** 64}: must be in [0, 2^64)"), ("--scenarios", "4,-1", "4,-1: scenario ids are"),
])
def test_counts_and_the_seed_are_checked_as_flags(flag, value, why, tmp_path, monkeypatch, capsys):
    """``--batch -1`` ran nothing and wrote a 0/0 campaign, ``--batch 0`` was a traceback,
    ``--in-flight -1`` waited forever, ``--seed -1`` an OverflowError: each is an ``error:``
    message naming the flag and the value (exit 2), before anything is written."""
    from ecam import distributed

    monkeypatch.setattr(distributed, "connect", no_cluster)
    jsonl = tmp_path / "runs.jsonl"
    with pytest.raises(SystemExit) as e:
        distributed.main(["campaign", "--address", "local", "--jsonl", str(jsonl)] + SMALL + [flag, value])
    assert e.value.code == 2
    assert f"error: argument {flag}: {why}" in capsys.readouterr().err
    assert not jsonl.exists()


def test_a_failed_join_leaves_no_jsonl_file_behind(tmp_path, monkeypatch, capsys):
    """The JSON Lines file is checked before the cluster is joined, but a join that fails removes
    the file this run made (a header and no record): the same command again is not refused for
    an existing --jsonl. A file with records, resumed, is kept."""
    from ecam import distributed

    def refused(address, quiet, num_cpus=None):
        raise ecam.EcamError(f"--address {address}: cannot join the Ray cluster: refused")

    monkeypatch.setattr(distributed, "connect", refused)
    jsonl = tmp_path / "runs.jsonl"
    args = ["campaign", "--address", f"{IP}:1", "--jsonl", str(jsonl)] + SMALL
    for _ in range(2):
        assert distributed.main(args) == 2
        assert capsys.readouterr().err == f"error: --address {IP}:1: cannot join the Ray cluster: refused\n"
        assert not jsonl.exists()
    s = distributed.Stream(str(jsonl), {"study": "test"}, resume=False)
    s.add([("grid:0", '{"i":0}')])
    s.close()
    again = distributed.Stream(str(jsonl), {"study": "test"}, resume=True)
    again.discard()
    kept = distributed.Stream(str(jsonl), {"study": "test"}, resume=True)
    kept.close()
    assert kept.done == {"grid:0": '{"i":0}'}


def test_a_worker_of_another_build_or_other_files_runs_nothing(tmp_path):
    """Each worker checks, before its first run, that its ecam build and the plan's input files
    are the driver's (the study header's): records of another build or of edited scenario
    files are refused at the source, naming the host and what differs."""
    from ecam import distributed
    from ecam.distributed import run_study_units, study_header, worker_expect

    scenario = tmp_path / "mine.toml"
    (tmp_path / "road.toml").write_text((ROOT / "networks/two-lane-two-way/road.toml").read_text())
    text = ("name = \"Oncoming\"\nroad = \"road.toml\"\n[ego]\nstate = [0.0, 1.8, 0.0, 20.0]\n"
            "[[obstacle]]\nstate = [40.0, 5.4, 3.141592653589793, 15.0]\ninputs = [0.3, 0.0]\n"
            "[sim]\nt_max = 0.2\nstrict_until = 0.2\n")
    scenario.write_text(text)
    plan = ecam.Plan(networks=str(ROOT / "networks"), files=(str(scenario),), models=("unicycle",),
                     protections=("on",))
    expect = worker_expect(study_header("campaign", plan.native(), plan=repr(plan)))
    [(key, record)] = run_study_units(plan, expect, [("grid:0", (("grid",), 0))])
    assert key == "grid:0" and json.loads(record)["scenario"] == 1
    with pytest.raises(ecam.EcamError, match=r"^worker on .*: another build of ecam than the driver's"):
        run_study_units(plan, dict(expect, build="0" * 16), [])
    scenario.write_text(text.replace("20.0]", "21.0]"))
    distributed._CHECKED.clear()  # a worker process of another node, which has not checked yet
    with pytest.raises(ecam.EcamError, match=r"other input files \(.*mine\.toml\) than the driver's"):
        run_study_units(plan, expect, [])
