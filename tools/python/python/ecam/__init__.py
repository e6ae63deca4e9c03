"""ecam from Python: emergency collision avoidance and mitigation by APF+MPC.

A thin layer over the Rust crates ``ecam-core`` and ``ecam-study`` (the native module
``ecam._ecam``): every behaviour is theirs, errors are :class:`EcamError` with the messages of
the ``ecam`` command line, and solves and runs release the GIL, so Python threads run them in
parallel. Arrays are numpy arrays. See docs/python.md.

>>> import ecam
>>> case = ecam.Scenario.load("networks/highway-2lane/case-ii.toml").cases()[0]
>>> ctrl = ecam.Controller(model="unicycle", settings={"horizon": 20}, road=case.road)
>>> out = ctrl.step(case.ego_state, case.obstacles)
>>> out.u, out.status, out.mode          # doctest: +SKIP
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _ecam
from ._ecam import Body, Case, EcamError, Model, Obstacle, Road, Runner, check_collision, overlaps

__all__ = [
    "Body", "Case", "Controller", "CoopResult", "EcamError", "Model", "Obstacle", "Plan", "Result", "Road",
    "Runner", "Scenario", "Settings", "StepResult", "bound", "campaign", "check_collision",
    "overlaps", "run", "sampled_case",
]


class Settings:
    """MPC settings (every field of a scenario file's ``[mpc]`` table, e.g. ``horizon``,
    ``dt``, ``charges = {"q_driver": 3.0}``), checked by ``MpcSettings::validate``; fields not
    given keep their defaults."""

    def __init__(self, fields: Optional[Mapping[str, Any]] = None, **more: Any) -> None:
        given = dict(fields or {}, **more)
        self._json = _ecam.settings_json(json.dumps(given))

    @classmethod
    def of(cls, settings: Union["Settings", Mapping[str, Any], None]) -> "Settings":
        """``settings`` as Settings (a dict is checked; None: the defaults)."""
        if isinstance(settings, Settings):
            return settings
        return cls(settings or {})

    def to_dict(self) -> Dict[str, Any]:
        """Every field, defaults filled in."""
        return json.loads(self._json)

    def __getitem__(self, name: str) -> Any:
        return self.to_dict()[name]

    def __repr__(self) -> str:
        return f"Settings({self.to_dict()!r})"


@dataclass
class StepResult:
    """One control step. With K egos, ``u`` is (K, 2), ``plan`` (K, N, 2), ``predicted_states``
    (K, N + 1, nx), ``next_state`` (K, nx), ``mode`` and ``contact`` are lists; with one ego they
    drop the first axis."""

    u: np.ndarray
    status: str
    plan: np.ndarray
    predicted_states: np.ndarray
    next_state: np.ndarray
    cost: float
    energy: float
    energy_next: float
    solve_time: float
    iterations: int
    qp_iterations: int
    predicted_collision: bool
    #: the thread's CPU time of the solve (s): solve_time less the waiting for a core
    cpu_time: Optional[float]
    #: "avoid" or "mitigate" (the collision is unavoidable: the plan was chosen by its contact)
    mode: Union[str, List[str]]
    #: the plan's predicted first contact: t (s from now), with, point (body frame), relative
    #: speed, driver_zone, zone_distance; None without a predicted collision
    contact: Union[Optional[dict], List[Optional[dict]]]
    raw: dict = field(repr=False)


def _obstacles(obstacles: Union[Iterable[Obstacle], np.ndarray, None]) -> List[Obstacle]:
    """Obstacle objects, or rows [X, Y, ψ, u] or [X, Y, ψ, u, r, a] (4.5 m × 1.8 m cars)."""
    if obstacles is None:
        return []
    out = []
    for o in obstacles:
        if isinstance(o, Obstacle):
            out.append(o)
        else:
            row = [float(v) for v in o]
            if len(row) not in (4, 6):
                raise EcamError(f"obstacle row {row}: expected [X, Y, psi, u] or [X, Y, psi, u, r, a]")
            out.append(Obstacle(row[:4], row[4:6] if len(row) == 6 else [0.0, 0.0]))
    return out


class Controller:
    """The MPC (paper: APF+MPC) for ``egos`` egos: one (``ecam_core::mpc::Controller``) or
    K ≥ 2 planned jointly (``CoopController``, the ego–ego energy included).

    ``model``: "unicycle", "bicycle" or a :class:`Model`; ``settings``: a dict or
    :class:`Settings`; ``road``: a :class:`Road` (None: no road); ``body``: the egos' :class:`Body`.
    """

    def __init__(self, model: Union[str, Model] = "unicycle", settings: Union[Settings, Mapping[str, Any], None] = None,
                 road: Optional[Road] = None, body: Optional[Body] = None, egos: int = 1) -> None:
        self.model = model if isinstance(model, Model) else Model(model)
        self.settings = Settings.of(settings)
        self._c = _ecam.Controller(self.model, self.settings._json, road, body, egos)
        self.egos = egos

    def step(self, ego_state: Union[Sequence[float], np.ndarray, Sequence[Sequence[float]]],
             obstacles: Union[Iterable[Obstacle], np.ndarray, None] = ()) -> StepResult:
        """One step from the ego state (K states for K egos) among ``obstacles``; bad input
        raises :class:`EcamError`, not converging is a ``status`` (never NaN)."""
        states = np.atleast_2d(np.asarray(ego_state, dtype=float))
        raw_json, plans, predicted = self._c.step_json([list(s) for s in states], _obstacles(obstacles))
        raw = json.loads(raw_json)
        one = self.egos == 1
        pick = (lambda v: v[0]) if one else (lambda v: v)
        u = np.asarray([raw["u"]] if one else raw["u"], dtype=float)
        nxt = np.asarray([raw["next_state"]] if one else raw["next_states"], dtype=float)
        return StepResult(
            u=pick(u), status=_snake(raw["status"]), plan=pick(np.asarray(plans, dtype=float)),
            predicted_states=pick(np.asarray(predicted, dtype=float)), next_state=pick(nxt),
            cost=raw["cost"], energy=raw["energy"], energy_next=raw["energy_next"],
            solve_time=raw["solve_time"], iterations=raw["iterations"], qp_iterations=raw.get("qp_iterations", 0),
            predicted_collision=raw["predicted_collision"], cpu_time=raw.get("cpu_time"),
            mode=_snake(raw["mode"]) if one else [_snake(m) for m in raw.get("modes", [])],
            contact=raw.get("contact") if one else raw.get("contacts", []), raw=raw)

    def reset(self) -> None:
        """Forget the warm start (a new emergency)."""
        self._c.reset()


def _snake(name: str) -> str:
    """"IterationLimit" -> "iteration_limit" (serde's variant names as Python strings)."""
    return "".join("_" + c.lower() if c.isupper() else c for c in name).lstrip("_")


class Scenario:
    """A scenario file (one case or a grid of cases), with numeric overrides."""

    def __init__(self, path: Union[str, os.PathLike], overrides: Optional[Mapping[str, float]] = None) -> None:
        self.path = os.fspath(path)
        self.overrides: Dict[str, float] = dict(overrides or {})
        self._cases = _ecam.load_cases(self.path, list(self.overrides.items()))

    @classmethod
    def load(cls, path: Union[str, os.PathLike]) -> "Scenario":
        """Read and check the file (errors name the file, the field and the value)."""
        return cls(path)

    def cases(self) -> List[Case]:
        """Every case: one, or each of the grid's."""
        return list(self._cases)

    def with_(self, **fields: float) -> "Scenario":
        """The file with numeric fields overridden, as ``--set``: dotted paths given as keywords
        with ``__`` for the dots (``mpc__horizon=30``) or as a dict (``**{"ego.state.3": 20}``)."""
        more = {k.replace("__", "."): float(v) for k, v in fields.items()}
        return Scenario(self.path, {**self.overrides, **more})

    def __len__(self) -> int:
        return len(self._cases)

    def __repr__(self) -> str:
        return f"Scenario({self.path!r}, {len(self._cases)} case(s))"


def sampled_case(path: Union[str, os.PathLike], seed: int, index: int) -> Case:
    """Case ``index`` of the Monte Carlo sample of ``seed`` of a scenario file (drawn from its
    ``[sample]`` ranges; ``ecam run FILE --sample-case I --seed S``)."""
    return _ecam.sampled_case(os.fspath(path), seed, index)


class Result:
    """A closed-loop run: ``outcome`` (dict: result "success" / "collision" / "stopped", with
    its time, what was hit, the driver zone), ``summary`` (the CLI's line), and the trajectory:
    ``t`` (steps), ``states`` (steps, nx), ``inputs`` (steps, 2), ``obstacles`` (steps, M, 4),
    ``solve_times`` (steps)."""

    def __init__(self, text: str, summary: str) -> None:
        self._text = text
        doc = json.loads(text)
        self.outcome: dict = doc["outcome"]
        self.strict: dict = doc["strict"]
        self.summary: str = summary
        self.replay: str = doc["replay"]
        samples = doc["samples"]
        nx, m = len(doc["final_ego"]), len(doc["final_obstacles"])
        self.t = np.asarray([s["t"] for s in samples], dtype=float)
        # (steps, …); a run that ended at t = 0 (the ego overlapping something) has no step
        self.states = np.asarray([s["ego"] for s in samples], dtype=float).reshape(-1, nx)
        self.inputs = np.asarray([s["u"] for s in samples], dtype=float).reshape(-1, 2)
        self.obstacles = np.asarray([s["obstacles"] for s in samples], dtype=float).reshape(-1, m, 4)
        self.solve_times = np.asarray([s["solve_time"] for s in samples], dtype=float)
        #: the steps' thread CPU times (s; NaN where a step did not measure one)
        self.cpu_times = np.asarray([s.get("cpu_time", float("nan")) for s in samples], dtype=float)
        self.final_state = np.asarray(doc["final_ego"], dtype=float)

    @property
    def success(self) -> bool:
        return self.outcome["result"] == "success"

    def to_json(self) -> str:
        """The ``ecam run --json`` document."""
        return self._text

    def __repr__(self) -> str:
        return f"Result({self.summary!r})"


class CoopResult:
    """A cooperative closed-loop run of K egos (a case with ``cooperative`` vehicles; ego 0 is
    the scenario's ego, then those vehicles in their order): ``outcomes`` and ``strict`` (a dict
    per ego, as ``Result.outcome``), ``summaries`` (the CLI's line per ego), and the trajectory
    with a first axis of K: ``states`` (K, steps, nx), ``inputs`` (K, steps, 2); ``t`` (steps),
    ``obstacles`` (steps, M, 4: the uncontrolled ones), ``ego_distances`` (steps, pairs),
    ``solve_times`` (steps)."""

    def __init__(self, text: str, summaries: List[str]) -> None:
        self._text = text
        doc = json.loads(text)
        self.outcomes: List[dict] = doc["outcomes"]
        self.strict: List[dict] = doc["strict"]
        self.summaries: List[str] = summaries
        self.replay: str = doc["replay"]
        self.ego_sources: List[Optional[int]] = doc["ego_sources"]
        samples = doc["samples"]
        k, nx = len(self.ego_sources), len(doc["final_egos"][0])
        self.t = np.asarray([s["t"] for s in samples], dtype=float)
        # (K, steps, …); a run that ended at t = 0 (the egos overlapping something) has no step
        self.states = np.asarray([s["egos"] for s in samples], dtype=float).reshape(-1, k, nx).transpose(1, 0, 2)
        self.inputs = np.asarray([s["u"] for s in samples], dtype=float).reshape(-1, k, 2).transpose(1, 0, 2)
        self.obstacles = np.asarray([s["obstacles"] for s in samples], dtype=float).reshape(-1, len(doc["final_obstacles"]), 4)
        self.ego_distances = np.asarray([s["ego_distances"] for s in samples], dtype=float).reshape(-1, k * (k - 1) // 2)
        self.solve_times = np.asarray([s["solve_time"] for s in samples], dtype=float)
        self.final_states = np.asarray(doc["final_egos"], dtype=float)

    @property
    def success(self) -> bool:
        """Every ego without a collision."""
        return all(o["result"] == "success" for o in self.outcomes)

    def to_json(self) -> str:
        """The ``ecam run --json`` document."""
        return self._text

    def __repr__(self) -> str:
        return f"CoopResult({self.summaries!r})"


def run(case: Case, cooperative: bool = True) -> Union[Result, CoopResult]:
    """Run ``case`` closed-loop with the MPC (GIL released), as ``ecam run``: a case with
    ``cooperative`` vehicles runs them as egos of one MPC (a ``CoopResult``) unless
    ``cooperative=False`` (the ego alone, those vehicles driving on with their file inputs:
    ``ecam run --no-cooperative``)."""
    if case.cooperative and cooperative:
        return CoopResult(*case.run_cooperative_json())
    return Result(*case.run_json())


def bound(case: Case, random: Optional[int] = None, strict: bool = False, first_moves: bool = False,
          cooperative: bool = True) -> dict:
    """The offline upper bound of ``case`` (``ecam bound``): ``avoidable`` and the plan found,
    with ``random`` random sequences after the exhaustive part (default: ``ecam bound``'s 4000);
    with ``strict``, by the strict rule (no contact until ``sim.strict_until``, 3 s); with
    ``first_moves``, the search seeded with the controller's other first moves (each input of
    the search's levels held 0.1 or 0.25 s, then the MPC: ``ecam bound --first-moves``). A case
    with ``cooperative`` vehicles is searched over all its egos' inputs, as ``ecam.run`` runs
    them (the plan's ``others``: the phases of egos 1 … K − 1), unless ``cooperative=False``
    (the ego alone, those vehicles driving on with their file inputs and schedules: ``ecam
    bound --no-cooperative``); there ``first_moves`` are each ego's in turn, the cooperative MPC
    driving the others."""
    return json.loads(case.bound_json(random, strict, first_moves, cooperative))


@dataclass(frozen=True)
class Plan:
    """What a campaign runs (``ecam campaign``'s flags); picklable, so that workers rebuild it."""

    networks: str = "networks"
    scenarios: Optional[Tuple[int, ...]] = None
    models: Optional[Tuple[str, ...]] = None
    protections: Optional[Tuple[str, ...]] = None
    controller: str = "mpc"
    q: Optional[float] = None
    jobs: Optional[int] = None
    overrides: Tuple[Tuple[str, float], ...] = ()
    qp: Optional[str] = None
    sample: Optional[int] = None
    seed: int = 0
    hj_cache: Optional[str] = None
    progress: bool = False
    #: a parameter profile set on every case (``--profile NAME``: networks/profiles/NAME.toml)
    profile: Optional[str] = None
    #: scenario files of one's own instead of the paper's scenarios (``--file``; scenario i is
    #: the i-th file)
    files: Tuple[str, ...] = ()
    #: a file's ``cooperative`` vehicles run as egos of one MPC with the scenario's ego (each
    #: case a cooperative run; False: ``--no-cooperative``, the ego alone)
    cooperative: bool = True

    def native(self) -> "_ecam.Plan":
        """The checked plan of ecam-study."""
        files = (self.files,) if isinstance(self.files, (str, os.PathLike)) else self.files
        lists = {k: (list(v) if v is not None else None) for k, v in
                 (("scenarios", self.scenarios), ("models", self.models), ("protections", self.protections))}
        return _ecam.Plan(self.networks, lists["scenarios"], lists["models"], lists["protections"], self.controller,
                          self.q, self.jobs, list(self.overrides), self.qp, self.sample, self.seed, self.hj_cache,
                          self.progress, self.profile, [str(f) for f in files], self.cooperative)


def campaign(plan: Optional[Plan] = None, json_path: Optional[str] = None, report: Optional[str] = None,
             **flags: Any) -> dict:
    """The campaign of ``plan`` (or of ``Plan(**flags)``) run here, in parallel (GIL released):
    the campaign JSON as a dict, or with ``sample=N`` the Monte Carlo JSON (rates with Wilson
    intervals beside the grid's); written to ``json_path`` and ``report`` as ``ecam campaign
    --no-bound`` writes them. Ctrl-C (``KeyboardInterrupt``, also a notebook's interrupt) starts
    no new run: ``json_path`` and ``report`` are written with the runs that ended (the JSON's
    ``interrupted`` counts the others), then the exception is raised. Larger studies:
    ``python -m ecam.distributed``."""
    if plan is not None and flags:
        raise EcamError(f"campaign: give a plan or its fields ({', '.join(sorted(flags))}), not both: "
                        "use dataclasses.replace(plan, ...)")
    p = plan if plan is not None else Plan(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in flags.items()})
    return json.loads(_ecam.campaign(p.native(), json_path, report, "ecam.campaign"))
