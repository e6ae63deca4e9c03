"""Studies that outgrow one machine, on a Ray cluster (docs/python.md):

    python -m ecam.distributed campaign --address ADDR --sample N --seed S --jsonl runs.jsonl \\
        --json out/mc.json --report out/mc
    python -m ecam.distributed sweep --address ADDR --charges 1,3,5,7 --jsonl sweep.jsonl --json out/sweep.json
    python -m ecam.distributed sumo --address ADDR --jsonl sumo.jsonl --json out/sumo-campaign.json

The work is split into tasks of ``--batch`` runs; each finished task's records are appended to
one JSON Lines file at once (flushed and synced), so a crash or a lost worker loses at most the
tasks in flight, Ray re-runs a task whose worker died, and ``--resume`` skips the runs the file
already holds. The JSON and report are written by the same code as the local commands
(``ecam campaign``, ``ecam sweep``, ``ecam sumo campaign``): equal seeds give byte-identical
Monte Carlo JSON locally and on Ray.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from typing import Callable, Dict, Iterable, List, Optional, Sequence, Tuple

import ecam

#: one unit of work: (key in the JSON Lines file, what the worker needs to run it)
Unit = Tuple[str, tuple]


# ---------------------------------------------------------------- worker side


_RUNNERS: Dict[Tuple[ecam.Plan, tuple], "ecam.Runner"] = {}


def _runner(plan: ecam.Plan, which: tuple) -> "ecam.Runner":
    """The worker process's runner of ``plan``'s sampled cases (("sample",)), its grid
    (("grid",)) or the sweep's campaign at charge q (("charge", q)), made once."""
    key = (plan, which)
    if key not in _RUNNERS:
        native = plan.native()
        sub = {"sample": lambda: native, "grid": native.grid, "charge": lambda: native.at_charge(which[1])}
        _RUNNERS[key] = ecam.Runner(sub[which[0]]())
    return _RUNNERS[key]


_CHECKED: set = set()


def check_worker(plan: ecam.Plan, expect: dict) -> None:
    """On a worker, before its first run of ``plan``: the ecam build and the plan's input files
    are the driver's (``expect``: the ``build`` and ``inputs`` of the study's header), so that
    records of another build, or of other scenario files, are not mixed into the study. An
    ``EcamError`` naming the host and what differs."""
    key = (plan, json.dumps(expect, sort_keys=True))
    if key in _CHECKED:
        return
    why = []
    if build_id() != expect["build"]:
        why.append("another build of ecam")
    mine, theirs = fingerprint(plan.native().input_files()), expect["inputs"]
    changed = sorted(p for p in set(mine) | set(theirs) if mine.get(p) != theirs.get(p))
    if changed:
        why.append(f"other input files ({', '.join(changed)})")
    if why:
        raise ecam.EcamError(f"worker on {socket.gethostname()}: {' and '.join(why)} than the driver's: "
                             "install the same ecam and files on every node")
    _CHECKED.add(key)


def run_study_units(plan: ecam.Plan, expect: dict, units: Sequence[Unit]) -> List[Tuple[str, str]]:
    """Campaign and sweep runs: (which, index), which as in :func:`_runner`, on a worker of the
    driver's build and files (:func:`check_worker`). Returns (key, record JSON) per unit."""
    check_worker(plan, expect)
    return [(key, _runner(plan, which).run(i)) for key, (which, i) in units]


def run_sumo_units(ecam_sumo: str, background: float, warmup: float, units: Sequence[Unit]) -> List[Tuple[str, str]]:
    """SUMO experiments: (file, case or None, cooperative) each in its own ``ecam-sumo``
    process (libsumo is one simulation per process), as ``ecam sumo campaign`` runs them.
    Returns (key, {"report": ...} or {"error": ...} as JSON) per unit."""
    out = []
    for key, (path, case, coop) in units:
        with tempfile.TemporaryDirectory(prefix="ecam-sumo-") as d:
            report = os.path.join(d, "report.json")
            cmd = [ecam_sumo, path] + (["--case", str(case)] if case is not None else []) + (["--cooperative"] if coop else [])
            cmd += ["--json", report, "--standalone", "--background", repr(background), "--warmup", repr(warmup)]
            p = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            if p.returncode == 0:
                with open(report) as f:
                    out.append((key, json.dumps({"report": json.load(f)})))
            else:
                out.append((key, json.dumps({"error": p.stderr.strip()})))
    return out


# ---------------------------------------------------------------- driver side


def fingerprint(paths: Iterable[str]) -> Dict[str, str]:
    """The SHA-256 of each file's bytes (its first 16 hex digits), by path: a study's inputs in
    its JSON Lines header, so that ``--resume`` refuses a file written before one changed."""
    out = {}
    for p in paths:
        try:
            with open(p, "rb") as f:
                out[str(p)] = hashlib.sha256(f.read()).hexdigest()[:16]
        except OSError as e:
            raise ecam.EcamError(f"{p}: cannot read: {e.strerror}")
    return out


def build_id() -> str:
    """The fingerprint of the native module (``ecam._ecam``) running this study: records of
    another build of ecam are not mixed with this one's."""
    return next(iter(fingerprint([ecam._ecam.__file__]).values()))


def study_header(study: str, native: "ecam._ecam.Plan", **more) -> dict:
    """The header of a campaign's or sweep's JSON Lines file: the study, its plan, the
    fingerprints of its scenario and road files, and the build."""
    return {"study": study, **more, "inputs": fingerprint(native.input_files()), "build": build_id()}


def worker_expect(header: dict) -> dict:
    """What every worker checks it shares with the driver (:func:`check_worker`)."""
    return {"build": header["build"], "inputs": header["inputs"]}


def why_other(was: object, now: dict) -> str:
    """Why a JSON Lines file whose header is ``was`` is not of the study ``now``."""
    if not isinstance(was, dict):
        return "it has no header line"
    why = []
    for k in sorted(set(was) | set(now)):
        a, b = was.get(k), now.get(k)
        if a == b:
            continue
        if a is None:
            why.append(f"it was written before studies recorded their {k}")
        elif k == "inputs" and isinstance(a, dict) and isinstance(b, dict):
            files = [p for p in sorted(set(a) | set(b)) if a.get(p) != b.get(p)]
            why.append(f"its inputs differ from this study's ({', '.join(files)} changed, or are not both's)")
        elif k == "build":
            why.append("it was written by another build of ecam")
        else:
            why.append(f"its {k} is {a!r}, this study's {b!r}")
    return "written by another study: " + "; ".join(why)


class Stream:
    """The JSON Lines file of a run: a header line naming the study, then one line per finished
    unit {"key": ..., "record": ...}. Opening it with ``resume`` reads the finished units (a torn
    last line, from a crash while writing, is dropped); without it the file must not exist.

    ``done`` maps each finished unit's key to its record as JSON text, as the worker returned it:
    the aggregation (native code) reads text, and text takes about a quarter of the memory of
    the parsed record (the grid campaign's records: 0.9 kB against 3.3 kB)."""

    def __init__(self, path: str, header: dict, resume: bool) -> None:
        self.path = path
        self.done: Dict[str, str] = {}
        #: whether this run made the file (what :meth:`discard` may remove)
        self.made = not os.path.exists(path)
        if os.path.exists(path) and not resume:
            raise ecam.EcamError(f"--jsonl {path}: exists (pass --resume to go on with it, or remove it)")
        if resume and os.path.exists(path):
            with open(path, "rb") as f:
                lines = f.read().split(b"\n")
            # keep: the end of the last whole line's text (blank lines before it are kept)
            good, keep, start = [], 0, 0
            for i, raw in enumerate(lines):
                end, start = start + len(raw), start + len(raw) + 1
                if not raw.strip():
                    continue
                try:
                    good.append(json.loads(raw))
                    keep = end
                except json.JSONDecodeError:
                    if i < len(lines) - 1 and any(x.strip() for x in lines[i + 1:]):
                        raise ecam.EcamError(f"--jsonl {path}: line {i + 1} is not JSON")
                    break
            if not good or good[0].get("header") != header:
                was = good[0].get("header") if good else None
                raise ecam.EcamError(f"--jsonl {path}: {why_other(was, header)}; run it into a new --jsonl file")
            for g in good[1:]:
                self.done[g["key"]] = json.dumps(g["record"], separators=(",", ":"))
            with open(path, "r+b") as f:
                # what follows the last whole line goes, and that line ends in a newline (a crash
                # may have cut the file just before it), so the next record starts a line
                f.truncate(keep)
                f.seek(keep)
                f.write(b"\n")
                f.flush()
                os.fsync(f.fileno())
        self.file = open(path, "a")
        if not self.done and os.path.getsize(path) == 0:
            self._write([{"header": header}])

    def _write(self, rows: Iterable[dict]) -> None:
        self._write_text("".join(json.dumps(r, separators=(",", ":")) + "\n" for r in rows))

    def _write_text(self, text: str) -> None:
        self.file.write(text)
        self.file.flush()
        os.fsync(self.file.fileno())

    def add(self, results: Sequence[Tuple[str, str]]) -> None:
        """Append the (key, record JSON) of finished units (each checked to be JSON, and put on one
        line)."""
        results = [(k, r if "\n" not in r else json.dumps(json.loads(r), separators=(",", ":"))) for k, r in results]
        for _, r in results:
            json.loads(r)
        self._write_text("".join('{"key":' + json.dumps(k) + ',"record":' + r.strip() + "}\n" for k, r in results))
        for k, r in results:
            self.done[k] = r

    def close(self) -> None:
        self.file.close()

    def discard(self) -> None:
        """Close the file, and remove it when this run made it and wrote no record into it (a
        header alone, which the next run without --resume would refuse as existing)."""
        self.close()
        if self.made and not self.done:
            try:
                os.remove(self.path)
            except FileNotFoundError:
                pass


class Progress:
    """One status line on stderr: runs done of total, rate, time left."""

    def __init__(self, total: int, already: int, quiet: bool) -> None:
        self.total, self.done, self.start_done, self.quiet = total, already, already, quiet
        self.t0 = self.last = time.monotonic()

    def advance(self, n: int) -> None:
        self.done += n
        now = time.monotonic()
        if self.quiet or (now - self.last < 1.0 and self.done < self.total):
            return
        self.last = now
        rate = (self.done - self.start_done) / max(now - self.t0, 1e-9)
        left = (self.total - self.done) / rate if rate > 0 else float("inf")
        sys.stderr.write(f"\r{self.done}/{self.total} runs, {rate:.1f} runs/s, {left:.0f} s left   ")
        if self.done >= self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def execute(units: List[Unit], remote: Callable, args: tuple, stream: Stream, batch: int, in_flight: int,
            quiet: bool) -> float:
    """Run the units not yet in ``stream`` as Ray tasks of ``batch`` units, at most ``in_flight``
    at a time, appending each task's records as it finishes; the wall time (s)."""
    import ray

    if batch < 1 or in_flight < 1:
        raise ecam.EcamError(f"--batch {batch}, --in-flight {in_flight}: each must be >= 1")
    todo = [u for u in units if u[0] not in stream.done]
    batches = [todo[i:i + batch] for i in range(0, len(todo), batch)]
    progress = Progress(len(units), len(units) - len(todo), quiet)
    t0 = time.monotonic()
    pending: list = []
    while batches or pending:
        while batches and len(pending) < in_flight:
            pending.append(remote.remote(*args, batches.pop(0)))
        ready, pending = ray.wait(pending, num_returns=1)
        for r in ready:
            results = ray.get(r)
            stream.add(results)
            progress.advance(len(results))
    return time.monotonic() - t0


def connect(address: str, quiet: bool, num_cpus: Optional[int] = None) -> int:
    """Join the Ray cluster at ``address`` ("local": start one here, of ``num_cpus`` CPUs or
    all); how many CPUs it has. A cluster that cannot be joined is an ``EcamError`` naming
    ``--address``."""
    import ray

    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    try:
        if address == "local":
            ray.init(include_dashboard=False, log_to_driver=not quiet, num_cpus=num_cpus)
        else:
            ray.init(address=address, log_to_driver=not quiet)
        return max(1, int(ray.cluster_resources().get("CPU", 1)))
    except Exception as e:  # what ray.init raises varies (ConnectionError, RuntimeError, ValueError)
        raise ecam.EcamError(f"--address {address}: cannot join the Ray cluster: {e}") from e


def start(a: argparse.Namespace, header: dict) -> Tuple[Stream, int]:
    """The study's JSON Lines file (``--jsonl``: checked against ``--resume``, its header written
    when new) and the Ray cluster joined (``--address``), in that order so that a file of
    another study is refused before a cluster starts; a failed join removes the file this run
    made, so that the next run need not pass --resume for a file of no record. The stream and
    the cluster's CPUs."""
    stream = Stream(a.jsonl, header, a.resume)
    try:
        return stream, connect(a.address, a.quiet, a.num_cpus)
    except BaseException:
        stream.discard()
        raise


def plan_of(a: argparse.Namespace, **more) -> ecam.Plan:
    both = lambda v, pair: tuple(pair) if v == "both" else (v,)  # noqa: E731
    return ecam.Plan(networks=a.networks, scenarios=tuple(a.scenarios) if a.scenarios else None,
                     models=both(a.model, ("unicycle", "bicycle")),
                     protections=both(getattr(a, "protection", "on"), ("on", "off")),
                     controller=getattr(a, "controller", "mpc"), q=getattr(a, "q", None),
                     overrides=tuple(a.set), qp=a.qp, sample=getattr(a, "sample", None), seed=getattr(a, "seed", 0),
                     hj_cache=getattr(a, "hj_cache", None), profile=a.profile, files=tuple(a.file),
                     cooperative=not a.no_cooperative, **more)


def study_remote():
    import ray

    return ray.remote(max_retries=5)(run_study_units)


def cmd_campaign(a: argparse.Namespace) -> int:
    plan = plan_of(a)
    native = plan.native()
    kind = "monte-carlo" if plan.sample else "campaign"
    ecam._ecam.check_outputs(native, kind, a.json, a.report, a.jsonl)
    sampled = len(ecam.Runner(native)) if plan.sample else 0
    grid = len(ecam.Runner(native.grid()))
    units = [(f"grid:{i}", (("grid",), i)) for i in range(grid)] + [(f"sample:{i}", (("sample",), i)) for i in range(sampled)]
    header = study_header(kind, native, plan=repr(plan))
    stream, cpus = start(a, header)
    wall = execute(units, study_remote(), (plan, worker_expect(header)), stream, a.batch, a.in_flight or 2 * cpus,
                   a.quiet)
    stream.close()
    lines = lambda prefix: [v for k, v in stream.done.items() if k.startswith(prefix)]  # noqa: E731
    command = "python -m ecam.distributed " + " ".join(sys.argv[1:])
    if plan.sample:
        for line in ecam._ecam.write_monte_carlo(native, lines("sample:"), lines("grid:"), a.json, a.report, command):
            print(line)
    else:
        s = json.loads(ecam._ecam.write_campaign(native, lines("grid:"), wall, a.json, a.report, command))
        for r in s["runs"]:
            print(f"{r['model']} model, protection {r['protection']}: success {r['successes']}/{r['cases']} = "
                  f"{r['success_rate']:.2f} %, driver-position collisions {r['driver_collisions']}/{r['cases']} = "
                  f"{r['driver_collision_rate']:.2f} %")
    print(f"{len(units)} runs on {cpus} Ray CPUs in {wall:.1f} s wall time; records in {a.jsonl}")
    return 0


def cmd_sweep(a: argparse.Namespace) -> int:
    plan = plan_of(a)
    native = plan.native()
    ecam._ecam.check_outputs(native, "sweep", a.json, a.report, a.jsonl)
    units: List[Unit] = []
    for q in a.charges:
        n = len(ecam.Runner(native.at_charge(q)))
        units += [(f"q={q!r}:{i}", (("charge", q), i)) for i in range(n)]
    header = study_header("sweep", native, plan=repr(plan), charges=a.charges)
    stream, cpus = start(a, header)
    wall = execute(units, study_remote(), (plan, worker_expect(header)), stream, a.batch, a.in_flight or 2 * cpus,
                   a.quiet)
    stream.close()
    rows = []
    for q in a.charges:
        recs = [v for k, v in stream.done.items() if k.startswith(f"q={q!r}:")]
        row = ecam._ecam.sweep_row(native, q, recs)
        r = json.loads(row)
        print(f"Q = {q} C: success {r['success_rate']:.2f} % ({r['successes']}/{r['cases']}), driver-position "
              f"collisions {r['driver_collision_rate']:.2f} % ({r['driver_collisions']}/{r['cases']})")
        rows.append(row)
    ecam._ecam.write_sweep(native, rows, a.json, a.report, "python -m ecam.distributed " + " ".join(sys.argv[1:]))
    print(f"{len(units)} runs on {cpus} Ray CPUs in {wall:.1f} s wall time; records in {a.jsonl}")
    return 0


def sumo_units(networks: str) -> List[Unit]:
    """The runs of ``ecam sumo campaign``: every networks/*/sumo-*.toml, every case of those
    naming a grid case file without ``case_index``; cooperative when the case file names
    cooperative vehicles."""
    import tomllib

    units = []
    for d in sorted(os.listdir(networks)):
        folder = os.path.join(networks, d)
        if not os.path.isdir(folder):
            continue
        for name in sorted(os.listdir(folder)):
            if not (name.startswith("sumo-") and name.endswith(".toml")):
                continue
            path = os.path.join(folder, name)
            with open(path, "rb") as f:
                exp = tomllib.load(f)
            case_file = os.path.join(folder, exp["case"]) if "case" in exp else None
            coop, n = False, 1
            if case_file:
                with open(case_file, "rb") as f:
                    coop = bool(tomllib.load(f).get("cooperative"))
                n = len(ecam.Scenario.load(case_file))
            cases: List[Optional[int]] = list(range(n)) if n > 1 and "case_index" not in exp else [None]
            units += [(f"{path}#{'' if k is None else k}", (path, k, coop)) for k in cases]
    return sorted(units, key=lambda u: u[1][0])


def sumo_summary(units: List[Unit], done: Dict[str, str], background: float, warmup: float) -> dict:
    """The JSON of ``ecam sumo campaign`` from the runs' reports (``done``: key → record JSON; the
    same counts, per ego of ecam: success in SUMO, at the standalone run's end, inconclusive,
    standalone success)."""
    rows, tot = [], dict(egos=0, sumo_success=0, sumo_inconclusive=0, sumo_success_at_standalone_end=0,
                         standalone_success=0, errors=0)
    for key, (path, case, _) in units:
        rec = json.loads(done[key])
        if "error" in rec:
            tot["errors"] += 1
            rows.append({"experiment": path, "case": case, "error": rec["error"]})
            continue
        v = rec["report"]
        ecam_egos = [e for e in v.get("egos", []) if e.get("control") == "ecam"]
        res = lambda e: e["outcome"].get("result")  # noqa: E731
        ok = sum(res(e) in ("success", "arrived") for e in ecam_egos)
        void = sum(res(e) == "inconclusive" for e in ecam_egos)
        alone = [bool(b) for b in (v.get("standalone") or {}).get("success", [])]
        a_ok = sum(alone[:len(ecam_egos)])
        trajs = (v.get("standalone") or {}).get("trajectories", [])

        def early(j, e):
            t_end = trajs[j][-1][0] if j < len(trajs) and trajs[j] else float("inf")
            o = e["outcome"]
            return res(e) in ("success", "arrived") or (res(e) == "collision" and o.get("t", 0) > t_end + 1e-9)

        s_early = sum(early(j, e) for j, e in enumerate(ecam_egos))
        tot["egos"] += len(ecam_egos)
        tot["sumo_success"] += ok
        tot["sumo_inconclusive"] += void
        tot["sumo_success_at_standalone_end"] += s_early
        tot["standalone_success"] += a_ok
        rows.append({"experiment": path, "case": case, "sumo_success": ok, "sumo_inconclusive": void,
                     "sumo_success_at_standalone_end": s_early, "egos": len(ecam_egos), "standalone_success": a_ok,
                     "standalone_egos": len(alone), "report": v})
    return {"background": background, "warmup": warmup, **tot, "experiments": rows}


def check_sumo_json(path: str, inputs: Sequence[str]) -> None:
    """Before any run: the sumo study's ``--json`` is none of its inputs (the experiment files,
    ecam-sumo, the JSON Lines file), not a directory, and writable: the check of the CLI's outputs."""
    ecam._ecam.check_output_file("--json", path, list(inputs))


def cmd_sumo(a: argparse.Namespace) -> int:
    import ray

    units = sumo_units(a.networks)
    if not units:
        raise ecam.EcamError(f"{a.networks}: no sumo-*.toml experiment files")
    exe = os.path.abspath(a.ecam_sumo)
    if a.json:
        check_sumo_json(a.json, [exe, a.jsonl] + [u[1][0] for u in units])
    header = {"study": "sumo", "networks": os.path.abspath(a.networks), "background": a.background,
              "warmup": a.warmup, "inputs": fingerprint([exe] + sorted({u[1][0] for u in units}))}
    stream, cpus = start(a, header)
    remote = ray.remote(max_retries=5)(run_sumo_units)
    wall = execute(units, remote, (exe, a.background, a.warmup), stream, a.batch, a.in_flight or 2 * cpus, a.quiet)
    stream.close()
    doc = sumo_summary(units, stream.done, a.background, a.warmup)
    n = max(doc["egos"], 1)
    print(f"success rate of the ecam egos: SUMO {doc['sumo_success']}/{doc['egos']} "
          f"({100 * doc['sumo_success'] / n:.0f}%), standalone {doc['standalone_success']}/{doc['egos']} "
          f"({100 * doc['standalone_success'] / n:.0f}%), {doc['errors']} runs failed; {len(units)} runs in {wall:.1f} s")
    if a.json:
        os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
        tmp = a.json + f".tmp-{os.getpid()}"
        with open(tmp, "w") as f:
            json.dump(doc, f, indent=2)
        os.replace(tmp, a.json)
    return 1 if doc["errors"] else 0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m ecam.distributed", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)

    def common(s: argparse.ArgumentParser, study: bool = True) -> None:
        s.add_argument("--address", required=True, help='the Ray cluster ("auto", "HOST:PORT"; "local" starts one here)')
        s.add_argument("--num-cpus", type=positive, default=None,
                       help='with --address local: the CPUs of that cluster (default: all)')
        s.add_argument("--jsonl", required=True, help="stream the records to this JSON Lines file")
        s.add_argument("--resume", action="store_true", help="go on with --jsonl: skip the runs it holds")
        s.add_argument("--batch", type=positive, default=16, help="runs per Ray task (default 16)")
        s.add_argument("--in-flight", type=positive, default=None, help="tasks queued at once (default 2 per cluster CPU)")
        s.add_argument("--networks", default="networks", help="the networks folder (the same path on every node)")
        s.add_argument("--quiet", action="store_true", help="no progress line")
        s.add_argument("--json", default=None, help="write the JSON summary here")
        if study:
            s.add_argument("--scenarios", type=scenario_list, default=None, metavar="ID,ID,...")
            s.add_argument("--file", action="append", default=[], metavar="FILE.toml",
                           help="a scenario file of your own instead of the paper's scenarios (repeatable)")
            s.add_argument("--no-cooperative", action="store_true",
                           help="with a file naming cooperative vehicles: control the ego alone")
            s.add_argument("--set", action="append", default=[], type=_override, metavar="FIELD=VALUE")
            s.add_argument("--qp", default=None)
            s.add_argument("--profile", default=None, metavar="NAME", help="a parameter profile (networks/profiles/NAME.toml)")
            s.add_argument("--report", default=None, help="write the Markdown report into this directory")

    c = sub.add_parser("campaign", help="ecam campaign (with --sample N: the Monte Carlo study)")
    common(c)
    c.add_argument("--model", default="both")
    c.add_argument("--protection", default="both")
    c.add_argument("--controller", default="mpc", choices=["mpc", "hj"])
    c.add_argument("--hj-cache", default=None)
    c.add_argument("--q", type=float, default=None)
    c.add_argument("--sample", type=positive, default=None, metavar="N", help="N cases per scenario from the [sample] ranges")
    c.add_argument("--seed", type=seed, default=0, help="the seed of the sample (an integer in [0, 2^64))")
    c.set_defaults(run=cmd_campaign)
    s = sub.add_parser("sweep", help="ecam sweep: the driver-charge sweep")
    common(s)
    s.add_argument("--model", default="unicycle", choices=["unicycle", "bicycle"])
    s.add_argument("--charges", type=lambda v: [float(x) for x in v.split(",")], default=[1.0, 3.0, 5.0, 7.0])
    s.set_defaults(run=cmd_sweep)
    u = sub.add_parser("sumo", help="ecam sumo campaign: every SUMO experiment, one ecam-sumo process per run")
    common(u, study=False)
    u.add_argument("--background", type=float, default=1.0)
    u.add_argument("--warmup", type=float, default=60.0)
    u.add_argument("--ecam-sumo", default="target/release/ecam-sumo", help="the ecam-sumo binary (the same path on every node)")
    u.set_defaults(run=cmd_sumo, batch=1)
    return p


def positive(v: str) -> int:
    """An argument that counts something (``--batch``, ``--in-flight``, ``--num-cpus``,
    ``--sample``): an integer >= 1. ``--batch 0`` would split nothing, ``--batch -1`` run
    nothing, ``--in-flight -1`` wait for no task forever."""
    try:
        n = int(v)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{v!r}: expected a whole number >= 1")
    if n < 1:
        raise argparse.ArgumentTypeError(f"{n}: must be >= 1")
    return n


def seed(v: str) -> int:
    """``--seed``: an integer in [0, 2^64), the range of the study's seeds."""
    try:
        n = int(v)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{v!r}: expected a whole number in [0, 2^64)")
    if not 0 <= n < 2 ** 64:
        raise argparse.ArgumentTypeError(f"{n}: must be in [0, 2^64)")
    return n


def scenario_list(v: str) -> List[int]:
    """``--scenarios 1,3``: scenario ids, each an integer >= 1."""
    try:
        ids = [int(x) for x in v.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{v!r}: expected scenario ids separated by commas (1,3)")
    if any(not 1 <= i < 2 ** 32 for i in ids):
        raise argparse.ArgumentTypeError(f"{v}: scenario ids are whole numbers >= 1")
    return ids


def _override(s: str) -> Tuple[str, float]:
    k, _, v = s.partition("=")
    try:
        return k.strip(), float(v)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{s!r}: expected FIELD=VALUE with a number")


def main(argv: Optional[Sequence[str]] = None) -> int:
    a = parser().parse_args(argv)
    try:
        return a.run(a)
    except ecam.EcamError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
