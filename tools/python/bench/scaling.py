"""Scaling figures of the Monte Carlo study (a benchmark, not a test; docs/python.md).

Runs per second of one campaign (unicycle, protection on, ``--sample N`` per scenario plus the
192 grid runs the Monte Carlo report sets beside them) run by the local runner (``ecam.campaign``,
the study library's worker pool) with 1 and 2 jobs, and by ``python -m ecam.distributed`` on a
one-node Ray cluster of 1 and 2 CPUs; the Ray path's overhead per run at the large size (target:
at most 5 % over the local runner), and the estimate of 10^6 runs x 4 configurations on 64 cores
from the measured cost of one run. Every configuration runs the same cases, and the Ray JSON is
checked byte-identical to the local one.

    .venv/bin/python tools/python/bench/scaling.py --small 250 --large 1250 --json out/scaling.json

Run it on an otherwise idle machine: the figures are wall times.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import ecam

ROOT = Path(__file__).resolve().parents[3]
NETWORKS = str(ROOT / "networks")
GRID_RUNS = 192  # the unicycle, protection-on grid of the 8 scenarios


def local(n: int, jobs: int, out: Path) -> float:
    """Wall time (s) of the local runner on ``n`` cases per scenario and the grid."""
    plan = ecam.Plan(networks=NETWORKS, models=("unicycle",), protections=("on",), sample=n, seed=1, jobs=jobs)
    t0 = time.monotonic()
    ecam.campaign(plan, json_path=str(out))
    return time.monotonic() - t0


def on_ray(n: int, cpus: int, out: Path, work: Path) -> tuple:
    """(wall time of the runs, wall time of the whole command incl. starting Ray) on a one-node
    cluster of ``cpus`` CPUs."""
    jsonl = work / f"ray-{n}-{cpus}.jsonl"
    cmd = [sys.executable, "-m", "ecam.distributed", "campaign", "--address", "local", "--num-cpus", str(cpus),
           "--networks", NETWORKS, "--jsonl", str(jsonl), "--json", str(out), "--quiet", "--model", "unicycle",
           "--protection", "on", "--sample", str(n), "--seed", "1"]
    t0 = time.monotonic()
    r = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ, RAY_USAGE_STATS_ENABLED="0"))
    total = time.monotonic() - t0
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{r.stdout}\n{r.stderr}")
    m = re.search(r"runs on \d+ Ray CPUs in ([0-9.]+) s wall time", r.stdout)
    if not m:
        raise SystemExit(f"no wall time in the output of {' '.join(cmd)}:\n{r.stdout}")
    return float(m.group(1)), total


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--small", type=int, default=250, help="cases per scenario for the 1-job and 1-worker rates")
    p.add_argument("--large", type=int, default=1250, help="cases per scenario for the 2-job / 2-worker overhead")
    p.add_argument("--json", help="write the figures here")
    a = p.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix="ecam-scaling-") as d:
        work = Path(d)
        for n, k in ((a.small, 1), (a.large, 2)):
            runs = 8 * n + GRID_RUNS
            ref, ray_json = work / f"local-{n}-{k}.json", work / f"ray-{n}-{k}.json"
            t_local = local(n, k, ref)
            t_ray, t_ray_total = on_ray(n, k, ray_json, work)
            same = ref.read_bytes() == ray_json.read_bytes()
            rows.append(dict(cases_per_scenario=n, runs=runs, workers=k, local_s=t_local, ray_runs_s=t_ray,
                             ray_command_s=t_ray_total, local_runs_per_s=runs / t_local, ray_runs_per_s=runs / t_ray,
                             ray_overhead_per_run_ms=1e3 * (t_ray - t_local) / runs,
                             ray_overhead_percent=100 * (t_ray / t_local - 1), identical_json=same))
            r = rows[-1]
            print(f"{runs} runs, {k} job(s) / Ray CPU(s): local {r['local_runs_per_s']:.1f} runs/s ({t_local:.1f} s), "
                  f"Ray {r['ray_runs_per_s']:.1f} runs/s ({t_ray:.1f} s; {t_ray_total:.1f} s with Ray's start), "
                  f"overhead {r['ray_overhead_percent']:+.1f} % = {r['ray_overhead_per_run_ms']:+.2f} ms per run, "
                  f"JSON {'identical' if same else 'DIFFERENT'}", flush=True)
    one, two = rows
    cost = one["local_s"] / one["runs"]  # CPU-seconds per run on one core
    efficiency = two["ray_runs_per_s"] / (2 * one["local_runs_per_s"])
    estimate_h = 4e6 * cost / (64 * min(efficiency, 1.0)) / 3600
    doc = dict(rows=rows, cost_per_run_s=cost, ray_2_cpu_efficiency=efficiency, estimate_1e6_x4_on_64_cores_h=estimate_h)
    print(f"one run: {1e3 * cost:.1f} ms of one core; Ray on 2 CPUs: {100 * efficiency:.0f} % of 2 x one job; "
          f"10^6 runs x 4 configurations on 64 cores at that efficiency: {estimate_h:.1f} h")
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps(doc, indent=2) + "\n")
    return 0 if all(r["identical_json"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
