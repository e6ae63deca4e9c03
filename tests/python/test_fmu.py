"""ecam's FMI 2.0 Co-Simulation FMUs (dist/ecam_controller.fmu, dist/ecam_vehicle.fmu):
validation by fmpy, the declared dependencies, the portable binary (glibc 2.17, stripped, no
build paths), the controller alone with recorded inputs, closed loops of controller + vehicle
FMUs in fmpy (step by step) and in libcosim (from an OSP system structure file), all against
the native run of Case I; the cooperative controller (n_egos = 2) against the native run of
Case IV; a C harness through the FMI 2.0 function types; robustness, memory (FMU states freed
with their instance, under valgrind), independence of instances and FMU-state round trips.

The FMUs are (re)built by ``cargo xtask fmu`` once per session (a no-op when up to date); the
native reference is ``Case::run()`` of networks/highway-3lane/case-i.toml, written as JSON by
``ecam-fmu-pack --native-run`` (built by the same cargo invocation as the FMUs), and of Case IV
``run_cooperative`` by ``ecam-fmu-pack --native-coop-run``."""

from __future__ import annotations

import json
import math
import os
import shutil
import struct
import subprocess
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest

from conftest import NETWORKS_DIR, REPO_ROOT

fmpy = pytest.importorskip("fmpy")
from fmpy import extract, read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

DIST = REPO_ROOT / "dist"
CTRL_FMU = DIST / "ecam_controller.fmu"
VEH_FMU = DIST / "ecam_vehicle.fmu"
CASE_I = NETWORKS_DIR / "highway-3lane" / "case-i.toml"
CASE_IV = NETWORKS_DIR / "highway-2lane" / "case-iv.toml"
# cargo xtask fmu builds for x86_64 Linux with glibc 2.17 (cargo zigbuild)
BUILD = Path(os.environ.get("CARGO_TARGET_DIR", REPO_ROOT / "target")) / "x86_64-unknown-linux-gnu" / "release"
PACK = BUILD / "ecam-fmu-pack"
LIB = BUILD / "libecam_fmu.so"
TOL = 1e-6  # m (and rad, m/s): trajectories of the FMUs vs the native run


# ---------------------------------------------------------------------------------------
# fixtures


@pytest.fixture(scope="session")
def fmus():
    """Build (or refresh) both FMUs; returns their paths."""
    subprocess.run(["cargo", "xtask", "fmu"], cwd=REPO_ROOT, check=True)
    assert CTRL_FMU.is_file() and VEH_FMU.is_file()
    return CTRL_FMU, VEH_FMU


@pytest.fixture(scope="session")
def case_i():
    with open(CASE_I, "rb") as f:
        return tomllib.load(f)


@pytest.fixture(scope="session")
def native(fmus, tmp_path_factory):
    """Case::run() of Case I (RunResult as JSON)."""
    out = tmp_path_factory.mktemp("native") / "case-i.json"
    subprocess.run([str(PACK), "--native-run", str(CASE_I), str(out)], check=True)
    r = json.loads(out.read_text())
    assert len(r["samples"]) >= 5
    return r


@pytest.fixture(scope="session")
def unzipped(fmus, tmp_path_factory):
    d = tmp_path_factory.mktemp("fmus")
    return {p.stem: Path(extract(str(p), unzipdir=str(d / p.stem))) for p in fmus}


def md(fmu):
    return read_model_description(str(fmu))


def vrs(desc):
    return {v.name: v.valueReference for v in desc.modelVariables}


def slave(unzipped, fmus, name, instance):
    path = CTRL_FMU if name == "ecam_controller" else VEH_FMU
    d = md(path)
    s = FMU2Slave(guid=d.guid, unzipDirectory=str(unzipped[name]), modelIdentifier=name, instanceName=instance)
    s.instantiate()
    return s, vrs(d)


def setup_controller(c, v, case, *, compensate=False):
    """Case I parameters and the constant obstacle data (the states come each step)."""
    c.setupExperiment(startTime=0.0)
    c.setString([v["road_file"]], ["highway-3lane/road.toml"])
    c.setInteger([v["model"], v["N"]], [0, case["mpc"]["horizon"]])
    c.setReal([v["T"], v["Q"]], [case["mpc"]["dt"], case["protection_q"]])
    c.setBoolean([v["protection"], v["compensate_lag"]], [case["protection"] == "on", compensate])
    ob = case["obstacle"][0]
    c.setReal([v["obs0.r_in"], v["obs0.a_in"]], list(ob["inputs"]))
    c.setBoolean([v["obs0.active"]], [True])
    c.enterInitializationMode()
    c.exitInitializationMode()


def setup_vehicle(s, v, x0, u=None):
    s.setupExperiment(startTime=0.0)
    s.setReal([v[f"x0.{n}"] for n in ["X", "Y", "psi", "u"]], list(x0))
    if u is not None:
        s.setReal([v["u.r"], v["u.a"]], list(u))
    s.enterInitializationMode()
    s.exitInitializationMode()


EGO = ["X", "Y", "psi", "u", "v", "r"]


def assert_matches_native(native, ego_states, controls=None):
    """ego_states[k]: the ego state at t_k = k*T from the FMUs; compare with the native samples
    (every control period up to the collision)."""
    samples = native["samples"]
    assert len(ego_states) >= len(samples)
    worst = 0.0
    for k, s in enumerate(samples):
        d = np.max(np.abs(np.array(ego_states[k][:4]) - np.array(s["ego"])))
        worst = max(worst, d)
        assert d <= TOL, f"step {k} (t = {s['t']}): FMU {ego_states[k][:4]} vs native {s['ego']}"
        if controls is not None:
            assert np.max(np.abs(np.array(controls[k]) - np.array(s["u"]))) <= 1e-9, f"control at step {k}"
    return worst


# ---------------------------------------------------------------------------------------
# packaging and validation


def test_fmus_validate(fmus):
    for f in fmus:
        assert validate_fmu(str(f)) == [], f
        with zipfile.ZipFile(f) as z:
            names = set(z.namelist())
        ident = f.stem
        assert {"modelDescription.xml", f"binaries/linux64/{ident}.so", "documentation/index.html"} <= names
    with zipfile.ZipFile(CTRL_FMU) as z:
        roads = {n for n in z.namelist() if n.startswith("resources/")}
    assert "resources/highway-3lane/road.toml" in roads
    assert len(roads) == len(list(NETWORKS_DIR.glob("*/road.toml")))


def test_model_descriptions(fmus):
    c, v = md(CTRL_FMU), md(VEH_FMU)
    assert c.guid != v.guid
    assert c.coSimulation.canGetAndSetFMUstate and c.coSimulation.canSerializeFMUstate
    assert not c.coSimulation.canBeInstantiatedOnlyOncePerProcess
    for d in (c, v):
        for var in d.modelVariables:
            assert var.description, var.name
            if var.type == "Real":
                assert var.unit, var.name
    names = vrs(c)
    for o in range(4):
        for f in ["X", "Y", "psi", "u", "r_in", "a_in", "length", "width", "active"]:
            assert f"obs{o}.{f}" in names
    for n in ["u.r", "u.a", "u.F_xT", "u.delta", "pred.X", "energy", "status", "solve_time", "predicted_collision", "cpu_time"]:
        assert n in names


def test_dependencies_are_declared(fmus):
    """Issue 15: without a `dependencies` attribute every output depends on every input (FMI
    2.0), and an importer with an algebraic-loop check finds a loop between the vehicle and
    the controller. Within a step no output depends on an input; in initialization mode the
    vehicle's state is its x0 parameters."""
    for f in fmus:
        d = md(f)
        assert len(d.outputs) > 0
        for u in d.outputs:
            assert u.dependencies == [], f"{f.stem}: {u.variable.name} depends on {u.dependencies}"
    v = md(VEH_FMU)
    init = {u.variable.name: [x.name for x in u.dependencies] for u in v.initialUnknowns}
    assert init["x.X"] == ["x0.X"] and init["x.r"] == ["x0.r"]
    c = md(CTRL_FMU)
    inputs = {x.name for x in c.modelVariables if x.causality == "input"}
    for u in c.initialUnknowns:  # with compensate_lag the first control comes from the inputs
        assert inputs <= {x.name for x in u.dependencies}, u.variable.name


def elf_sections(data):
    """(name, type, offset, size, link) of every section of a 64-bit little-endian ELF."""
    assert data[:4] == b"\x7fELF" and data[4] == 2 and data[5] == 1, "a 64-bit little-endian ELF"
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", data, 0x3A)
    raw = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]
    names = raw[shstrndx]

    def name(off):
        start = names[4] + off
        return data[start:data.index(b"\0", start)].decode()

    return [(name(r[0]), r[1], r[4], r[5], r[6]) for r in raw]


def glibc_versions(path):
    """The GLIBC_x.y versions the binary needs, from its .gnu.version_r section (SHT_GNU_verneed)."""
    data = path.read_bytes()
    secs = elf_sections(data)
    need = [s for s in secs if s[1] == 0x6FFFFFFE]
    assert need, "no version-needs section"
    _, _, off, _, link = need[0]
    strtab = secs[link][2]

    def string(o):
        return data[strtab + o:data.index(b"\0", strtab + o)].decode()

    out, vn = set(), off
    while True:
        _, cnt, _, aux, nxt = struct.unpack_from("<HHIII", data, vn)
        a = vn + aux
        for _ in range(cnt):
            _, _, _, name, anext = struct.unpack_from("<IHHII", data, a)
            if string(name).startswith("GLIBC_"):
                out.add(tuple(int(x) for x in string(name)[6:].split(".")))
            a += anext
        if nxt == 0:
            return out
        vn += nxt


def test_binary_needs_no_glibc_newer_than_2_17(fmus):
    """Issue 15: the binaries needed GLIBC 2.35 and would not load on Ubuntu 20.04, Debian 11
    or RHEL 8/9."""
    for f in fmus:
        with zipfile.ZipFile(f) as z:
            so = z.read(f"binaries/linux64/{f.stem}.so")
        assert so == LIB.read_bytes(), "the FMUs ship the portable build"
    versions = glibc_versions(LIB)
    assert versions, "links against glibc"
    newest = max(versions)
    print(f"{LIB.name}: {LIB.stat().st_size} bytes, newest symbol version GLIBC_{'.'.join(map(str, newest))}")
    assert newest <= (2, 17), f"needs GLIBC_{'.'.join(map(str, newest))}"


def test_binary_is_stripped_without_build_paths(fmus):
    """Issue 15: the .so was 13 MB, unstripped, with build paths embedded."""
    data = LIB.read_bytes()
    names = {s[0] for s in elf_sections(data)}
    assert ".symtab" not in names and not any(n.startswith(".debug") for n in names), sorted(names)
    for p in {str(REPO_ROOT), str(Path.home() / ".cargo"), os.environ.get("CARGO_HOME", "/nonexistent-cargo-home")}:
        assert p.encode() not in data, f"the binary embeds {p}"
    assert LIB.stat().st_size < 4_000_000, LIB.stat().st_size


# ---------------------------------------------------------------------------------------
# against the native run


def test_controller_alone_with_recorded_inputs(fmus, native, case_i):
    """simulate_fmu with the native run's ego and obstacle states as inputs: the controls
    recorded after each step equal the native ones (one-step semantics: the output at t_k+1 is
    the plan from the inputs at t_k)."""
    samples = native["samples"]
    dt = native["dt"]
    n = len(samples)
    fields = [("time", np.float64)] + [(f"ego.{e}", np.float64) for e in EGO[:4]]
    fields += [(f"obs0.{e}", np.float64) for e in EGO[:4]]
    sig = np.zeros(n + 1, dtype=np.dtype(fields))
    for k in range(n + 1):
        s = samples[min(k, n - 1)]
        sig["time"][k] = k * dt  # fmpy's communication points
        for i, e in enumerate(EGO[:4]):
            sig[f"ego.{e}"][k] = s["ego"][i]
            sig[f"obs0.{e}"][k] = s["obstacles"][0][i]
    ob = case_i["obstacle"][0]
    res = simulate_fmu(
        str(CTRL_FMU),
        start_time=0.0,
        stop_time=n * dt,
        step_size=dt,
        output_interval=dt,
        input=sig,
        start_values={
            "road_file": "highway-3lane/road.toml",
            "obs0.active": True,
            "obs0.r_in": ob["inputs"][0],
            "obs0.a_in": ob["inputs"][1],
        },
        output=["u.r", "u.a", "pred.X", "pred.Y", "status", "energy", "solve_time", "cpu_time"],
    )
    assert len(res) == n + 1
    for k in range(n):
        got = [res["u.r"][k + 1], res["u.a"][k + 1]]
        assert np.max(np.abs(np.array(got) - np.array(samples[k]["u"]))) <= 1e-9, f"step {k}: {got} vs {samples[k]['u']}"
        # the predicted next state is an Euler step from the input state: within a few cm of the truth
        if k + 1 < n:
            assert abs(res["pred.X"][k + 1] - samples[k + 1]["ego"][0]) < 0.05
    assert all(s in range(0, 6) for s in res["status"][1:])
    # every step's thread CPU time: positive, never more than its wall time
    assert all(0 < c <= w + 1e-3 for c, w in zip(res["cpu_time"][1:], res["solve_time"][1:]))


def run_fmpy_loop(unzipped, fmus, case, steps, *, name="ctrl"):
    c, cv = slave(unzipped, fmus, "ecam_controller", name)
    e, ev = slave(unzipped, fmus, "ecam_vehicle", name + "-ego")
    o, ov = slave(unzipped, fmus, "ecam_vehicle", name + "-obstacle")
    dt = case["mpc"]["dt"]
    setup_controller(c, cv, case)
    setup_vehicle(e, ev, case["ego"]["state"])
    ob = case["obstacle"][0]
    setup_vehicle(o, ov, ob["state"], ob["inputs"])
    xs, us = [], []
    x_vr = [ev[f"x.{n}"] for n in EGO]
    t = 0.0
    for _ in range(steps):
        z = e.getReal(x_vr)
        zo = o.getReal(x_vr[:4])
        xs.append(z)
        c.setReal([cv[f"ego.{n}"] for n in EGO], z)
        c.setReal([cv[f"obs0.{n}"] for n in EGO[:4]], zo)
        c.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        u = c.getReal([cv["u.r"], cv["u.a"]])
        us.append(u)
        e.setReal([ev["u.r"], ev["u.a"]], u)
        e.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        o.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        t += dt
    for s in (c, e, o):
        s.terminate()
        s.freeInstance()
    return xs, us


def test_closed_loop_fmpy(unzipped, fmus, native, case_i):
    """Controller + ego vehicle + obstacle vehicle FMUs, stepped by fmpy's FMU2Slave in the
    order controller, then plants (no Python physics): the native trajectory."""
    xs, us = run_fmpy_loop(unzipped, fmus, case_i, len(native["samples"]))
    worst = assert_matches_native(native, xs, us)
    print(f"fmpy closed loop: max deviation from the native run {worst:.3e} m")


OSP_NS = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"


def osp_file(tmp, case, *, compensate):
    dt = case["mpc"]["dt"]
    ob = case["obstacle"][0]
    ego = case["ego"]["state"]

    def real(name, v):
        return f'<InitialValue variable="{name}"><Real value="{v!r}"/></InitialValue>'

    def boolean(name, v):
        return f'<InitialValue variable="{name}"><Boolean value="{str(v).lower()}"/></InitialValue>'

    ctrl_iv = [
        '<InitialValue variable="road_file"><String value="highway-3lane/road.toml"/></InitialValue>',
        boolean("compensate_lag", compensate),
        boolean("obs0.active", True),
        real("obs0.r_in", ob["inputs"][0]),
        real("obs0.a_in", ob["inputs"][1]),
    ]
    ctrl_iv += [real(f"ego.{n}", x) for n, x in zip(EGO, ego)]
    ctrl_iv += [real(f"obs0.{n}", x) for n, x in zip(EGO, ob["state"])]
    ego_iv = [real(f"x0.{n}", x) for n, x in zip(EGO, ego)]
    obs_iv = [real(f"x0.{n}", x) for n, x in zip(EGO, ob["state"])]
    obs_iv += [real("u.r", ob["inputs"][0]), real("u.a", ob["inputs"][1])]

    def sim(name, fmu, ivs):
        return f'<Simulator name="{name}" source="{fmu.as_uri()}"><InitialValues>{"".join(ivs)}</InitialValues></Simulator>'

    def conn(a, va, b, vb):
        return f'<VariableConnection><Variable simulator="{a}" name="{va}"/><Variable simulator="{b}" name="{vb}"/></VariableConnection>'

    conns = [conn("ego", f"x.{n}", "controller", f"ego.{n}") for n in EGO]
    conns += [conn("obstacle", f"x.{n}", "controller", f"obs0.{n}") for n in EGO[:4]]
    conns += [conn("controller", "u.r", "ego", "u.r"), conn("controller", "u.a", "ego", "u.a")]
    text = f"""<?xml version="1.0" encoding="utf-8"?>
<OspSystemStructure xmlns="{OSP_NS}" version="0.1">
  <StartTime>0.0</StartTime>
  <BaseStepSize>{dt!r}</BaseStepSize>
  <Algorithm>fixedStep</Algorithm>
  <Simulators>
    {sim("controller", CTRL_FMU, ctrl_iv)}
    {sim("ego", VEH_FMU, ego_iv)}
    {sim("obstacle", VEH_FMU, obs_iv)}
  </Simulators>
  <Connections>
    {"".join(conns)}
  </Connections>
</OspSystemStructure>
"""
    p = tmp / "OspSystemStructure.xml"
    p.write_text(text)
    return p


def run_libcosim(tmp, case, steps, *, compensate):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.FATAL)
    for f in (CTRL_FMU, VEH_FMU):  # a missing FMU segfaults libcosim
        assert f.is_file()
    path = osp_file(tmp, case, compensate=compensate)
    ex = CosimExecution.from_osp_config_file(str(path))
    assert ex is not None and ex.num_slaves() == 3
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    ego = ex.slave_index_from_instance_name("ego")
    ctrl = ex.slave_index_from_instance_name("controller")
    evr = vrs(md(VEH_FMU))
    cvr = vrs(md(CTRL_FMU))
    xs, us = [list(case["ego"]["state"]) + [0.0, 0.0]], []
    for _ in range(steps):
        assert ex.step(1)
        xs.append(obs.last_real_values(ego, [evr[f"x.{n}"] for n in EGO]))
        us.append(obs.last_real_values(ctrl, [cvr["u.r"], cvr["u.a"]]))
    return xs, us


def test_closed_loop_libcosim(tmp_path, native, case_i):
    """The same loop run by libcosim from an OSP system structure file. libcosim's fixed-step
    algorithm passes values once per step (Jacobi: every FMU steps from the outputs of the
    previous communication point), so the controller runs with compensate_lag = true: it
    predicts the ego and the obstacle to the end of the step and plans from there, and the
    first control comes from initialization mode. The result is the native trajectory."""
    xs, _ = run_libcosim(tmp_path, case_i, len(native["samples"]), compensate=True)
    worst = assert_matches_native(native, xs)
    print(f"libcosim closed loop: max deviation from the native run {worst:.3e} m")


def test_libcosim_without_compensation_has_the_one_step_lag(tmp_path, unzipped, fmus, native, case_i):
    """Without compensate_lag the libcosim loop applies each control one period late: the
    same as fmpy driven in libcosim's (Jacobi) order, and not the native run."""
    n = len(native["samples"])
    xs, us = run_libcosim(tmp_path, case_i, n, compensate=False)
    # the Jacobi order, by hand in fmpy: every FMU steps from the previous outputs
    c, cv = slave(unzipped, fmus, "ecam_controller", "jc")
    e, ev = slave(unzipped, fmus, "ecam_vehicle", "je")
    o, ov = slave(unzipped, fmus, "ecam_vehicle", "jo")
    setup_controller(c, cv, case_i)
    setup_vehicle(e, ev, case_i["ego"]["state"])
    ob = case_i["obstacle"][0]
    setup_vehicle(o, ov, ob["state"], ob["inputs"])
    dt = case_i["mpc"]["dt"]
    x_vr = [ev[f"x.{k}"] for k in EGO]
    t = 0.0
    for k in range(n):
        z, zo, u = e.getReal(x_vr), o.getReal(x_vr[:4]), c.getReal([cv["u.r"], cv["u.a"]])
        c.setReal([cv[f"ego.{q}"] for q in EGO], z)
        c.setReal([cv[f"obs0.{q}"] for q in EGO[:4]], zo)
        e.setReal([ev["u.r"], ev["u.a"]], u)
        for s in (c, e, o):
            s.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        t += dt
        assert np.max(np.abs(np.array(e.getReal(x_vr)) - np.array(xs[k + 1]))) <= 1e-9, f"step {k}"
    for s in (c, e, o):
        s.freeInstance()
    # the lag shows: the ego's first step ran with the output's initial value 0; the output
    # after the first step is the plan from t0 (applied over the second period)
    assert us[0] == pytest.approx(native["samples"][0]["u"])
    assert np.max(np.abs(np.array(xs[3][:2]) - np.array(native["samples"][3]["ego"][:2]))) > 1e-3


# ---------------------------------------------------------------------------------------
# C harness


@pytest.fixture(scope="session")
def harness(unzipped, tmp_path_factory):
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc) on PATH")
    d = tmp_path_factory.mktemp("harness")
    lines = []
    for prefix, f in (("VC_", CTRL_FMU), ("VV_", VEH_FMU)):
        for name, vr in vrs(md(f)).items():
            lines.append(f"#define {prefix}{name.replace('.', '_')} {vr}u")
    (d / "vr.h").write_text("\n".join(lines) + "\n")
    so = unzipped["ecam_controller"] / "binaries" / "linux64" / "ecam_controller.so"
    exe = d / "harness"
    subprocess.run(
        [cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I", str(REPO_ROOT / "tests" / "c"), "-I", str(d),
         str(REPO_ROOT / "tests" / "c" / "harness.c"), str(so), f"-Wl,-rpath,{so.parent}", "-lm", "-o", str(exe)],
        check=True,
    )
    res = (unzipped["ecam_controller"] / "resources").as_uri()
    return exe, md(CTRL_FMU).guid, md(VEH_FMU).guid, res


def test_c_harness_robustness(harness):
    exe, cg, vg, res = harness
    r = subprocess.run([str(exe), "robust", cg, vg, res], capture_output=True, text=True, timeout=120)
    print(r.stdout, r.stderr)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("ok ")


def test_c_harness_benchmark(harness):
    exe, cg, vg, res = harness
    r = subprocess.run([str(exe), "bench", cg, vg, res, "10"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    print(r.stdout)
    assert "fmu_step_mean_us=" in r.stdout


def test_fmu_states_are_freed_with_the_instance(harness):
    """Issue 15: FMU states not freed before fmi2FreeInstance leaked (7.5 KB per controller
    state). valgrind reports no definitely lost block when the harness leaves its states to
    fmi2FreeInstance."""
    exe, cg, vg, res = harness
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("no valgrind on PATH")
    r = subprocess.run(
        [valgrind, "--leak-check=full", "--errors-for-leak-kinds=definite", "--error-exitcode=3",
         str(exe), "states", cg, vg, res],
        capture_output=True, text=True, timeout=300,
    )
    print(r.stdout, r.stderr[-3000:])
    assert r.stdout.startswith("ok "), r.stdout
    assert "definitely lost: 0 bytes" in r.stderr or "no leaks are possible" in r.stderr, r.stderr[-3000:]
    assert r.returncode == 0, r.stderr[-3000:]


# ---------------------------------------------------------------------------------------
# robustness through fmpy, memory, instances, FMU state


def test_instantiate_free_1000_cycles_without_growth(unzipped, fmus):
    d = md(CTRL_FMU)

    def rss_kb():
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
        return 0

    s = FMU2Slave(guid=d.guid, unzipDirectory=str(unzipped["ecam_controller"]), modelIdentifier="ecam_controller",
                  instanceName="cycles")

    def cycle():
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        s.terminate()
        # fmi2FreeInstance only: FMU2Slave.freeInstance() also unloads the library
        s.fmi2FreeInstance(s.component)

    for _ in range(100):  # warm up allocator pools
        cycle()
    before = rss_kb()
    for _ in range(1000):
        cycle()
    after = rss_kb()
    s.instantiate()
    s.freeInstance()
    assert after - before < 2048, f"RSS grew by {after - before} kB over 1000 cycles"


def controller_outputs_with_recorded_inputs(c, cv, native, steps):
    dt = native["dt"]
    out = []
    for k in range(steps):
        s = native["samples"][k]
        c.setReal([cv[f"ego.{n}"] for n in EGO[:4]], s["ego"])
        c.setReal([cv[f"obs0.{n}"] for n in EGO[:4]], s["obstacles"][0])
        c.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
        out.append(c.getReal([cv["u.r"], cv["u.a"], cv["energy"], cv["pred.X"], cv["pred.Y"]]))
    return out


def test_two_instances_alternately_equal_each_alone(unzipped, fmus, native, case_i):
    n = len(native["samples"])
    off = dict(case_i, protection="off")
    alone = []
    for case in (case_i, off):
        c, cv = slave(unzipped, fmus, "ecam_controller", "alone")
        setup_controller(c, cv, case)
        alone.append(controller_outputs_with_recorded_inputs(c, cv, native, n))
        c.freeInstance()
    assert alone[0] != alone[1]  # protection changes the plan
    a, cv = slave(unzipped, fmus, "ecam_controller", "a")
    b, _ = slave(unzipped, fmus, "ecam_controller", "b")
    setup_controller(a, cv, case_i)
    setup_controller(b, cv, off)
    dt = native["dt"]
    got = [[], []]
    for k in range(n):
        s = native["samples"][k]
        for i, c in enumerate((a, b)):
            c.setReal([cv[f"ego.{q}"] for q in EGO[:4]], s["ego"])
            c.setReal([cv[f"obs0.{q}"] for q in EGO[:4]], s["obstacles"][0])
            c.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
            got[i].append(c.getReal([cv["u.r"], cv["u.a"], cv["energy"], cv["pred.X"], cv["pred.Y"]]))
    a.freeInstance()
    b.freeInstance()
    assert got == alone


def test_fmu_state_round_trips_reproduce_the_run(unzipped, fmus, native, case_i):
    n = len(native["samples"])
    half = n // 2
    dt = native["dt"]
    c, cv = slave(unzipped, fmus, "ecam_controller", "state")
    setup_controller(c, cv, case_i)
    first = controller_outputs_with_recorded_inputs(c, cv, native, half)
    state = c.getFMUstate()
    blob = c.serializeFMUstate(state)
    ref = []
    for k in range(half, n):
        s = native["samples"][k]
        c.setReal([cv[f"ego.{q}"] for q in EGO[:4]], s["ego"])
        c.setReal([cv[f"obs0.{q}"] for q in EGO[:4]], s["obstacles"][0])
        c.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
        ref.append(c.getReal([cv["u.r"], cv["u.a"], cv["energy"], cv["pred.X"], cv["pred.Y"]]))

    def replay(inst):
        out = []
        for k in range(half, n):
            s = native["samples"][k]
            inst.setReal([cv[f"ego.{q}"] for q in EGO[:4]], s["ego"])
            inst.setReal([cv[f"obs0.{q}"] for q in EGO[:4]], s["obstacles"][0])
            inst.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
            out.append(inst.getReal([cv["u.r"], cv["u.a"], cv["energy"], cv["pred.X"], cv["pred.Y"]]))
        return out

    c.setFMUstate(state)
    assert replay(c) == ref
    c.setFMUstate(state)
    assert replay(c) == ref
    c.freeFMUstate(state)
    # deserialised into a fresh instance in another slot
    d, _ = slave(unzipped, fmus, "ecam_controller", "restored")
    st2 = d.deSerializeFMUstate(blob)
    d.setFMUstate(st2)
    assert replay(d) == ref
    d.freeFMUstate(st2)
    d.freeInstance()
    c.freeInstance()
    assert len(first) == half
    # and the whole controller sequence equals the native controls
    for k, u in enumerate(first + ref):
        assert u[:2] == pytest.approx(native["samples"][k]["u"], abs=1e-9)


def test_bad_calls_through_fmpy_raise_not_crash(unzipped, fmus):
    from fmpy.fmi1 import FMICallException

    d = md(VEH_FMU)
    v = vrs(d)
    s = FMU2Slave(guid=d.guid, unzipDirectory=str(unzipped["ecam_vehicle"]), modelIdentifier="ecam_vehicle",
                  instanceName="bad")
    s.instantiate()
    with pytest.raises(FMICallException):
        s.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
    s.reset()
    with pytest.raises(FMICallException):
        s.setReal([v["u.a"]], [math.nan])
    s.reset()
    with pytest.raises(FMICallException):
        s.getReal([v["x.X"]])
    s.reset()
    with pytest.raises(FMICallException):
        s.setReal([123456], [1.0])
    s.freeInstance()
    wrong = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=str(unzipped["ecam_vehicle"]),
                      modelIdentifier="ecam_vehicle", instanceName="wrong")
    with pytest.raises(Exception):
        wrong.instantiate()


# ---------------------------------------------------------------------------------------
# the cooperative controller (n_egos = 2) against the native run of Case IV


@pytest.fixture(scope="session")
def native_coop(fmus, tmp_path_factory):
    """run_cooperative() of Case IV (CoopRunResult as JSON)."""
    out = tmp_path_factory.mktemp("native") / "case-iv.json"
    subprocess.run([str(PACK), "--native-coop-run", str(CASE_IV), str(out)], check=True)
    r = json.loads(out.read_text())
    assert len(r["samples"]) >= 5 and len(r["samples"][0]["egos"]) == 2
    return r


def test_cooperative_controller_matches_native_case_iv(unzipped, fmus, native_coop):
    """One controller FMU with n_egos = 2 plans both egos of Case IV jointly: given the
    native run's states of the two egos and the obstacle at every step, its controls u.* and
    u1.* are the native cooperative controller's (to 1e-9)."""
    with open(CASE_IV, "rb") as f:
        case = tomllib.load(f)
    c, cv = slave(unzipped, fmus, "ecam_controller", "coop")
    c.setupExperiment(startTime=0.0)
    c.setString([cv["road_file"]], ["highway-2lane/road.toml"])
    c.setInteger([cv["n_egos"], cv["N"]], [2, case["mpc"]["horizon"]])
    c.setReal([cv["T"], cv["Q"]], [case["mpc"]["dt"], case["protection_q"]])
    c.setBoolean([cv["protection"], cv["obs0.active"]], [case["protection"] == "on", True])
    ob = case["obstacle"][0]  # the obstacle that stays one; obstacle 1 is ego 1
    c.setReal([cv["obs0.r_in"], cv["obs0.a_in"]], list(ob["inputs"]))
    c.enterInitializationMode()
    c.exitInitializationMode()
    dt = native_coop["dt"]
    samples = native_coop["samples"]
    outs = [cv["u.r"], cv["u.a"], cv["u1.r"], cv["u1.a"]]

    def step(inst, k):
        s = samples[k]
        for e, prefix in enumerate(["ego", "ego1"]):
            inst.setReal([cv[f"{prefix}.{n}"] for n in EGO[:4]], s["egos"][e][:4])
        inst.setReal([cv[f"obs0.{n}"] for n in EGO[:4]], s["obstacles"][0])
        inst.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
        return inst.getReal(outs)

    worst, got, half = 0.0, [], len(samples) // 2
    for k, s in enumerate(samples):
        if k == half:  # the cooperative controller's memory is part of the FMU state
            blob = c.serializeFMUstate(c.getFMUstate())
        got.append(step(c, k))
        want = s["u"][0] + s["u"][1]
        d = max(abs(a - b) for a, b in zip(got[-1], want))
        worst = max(worst, d)
        assert d <= 1e-9, f"step {k} (t = {s['t']}): FMU {got[-1]} vs native {want}"
    c.setFMUstate(c.deSerializeFMUstate(blob))
    assert [step(c, k) for k in range(half, len(samples))] == got[half:], "the restored state replays the run"
    c.terminate()
    c.freeInstance()
    print(f"cooperative FMU vs native Case IV: {len(samples)} steps, max control difference {worst:.3e}")
