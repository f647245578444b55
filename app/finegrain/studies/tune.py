"""Tuning: optuna searches link weights and unit parameters of a network over training episodes.

The parameters are picked by patterns (``safe_path.* -> turn_choices.*`` for links, ``safe_path.*`` with a field
for units); a shared parameter gives one value to everything its pattern picks (the paper's place coding: nine
links, one weight). Each trial is the network with its values, run on the training seeds; its objective is the
mean over episodes of reaching the goal, less the collisions and the time as the spec weighs them. The trials
live in optuna's tables in the study database, so running the same spec again resumes the search; the best few
are then run on validation seeds the search never saw, and the winner is stored as a version whose paired
comparison against its parent (a study of both on the validation seeds) is the tuning's result.
"""

from __future__ import annotations

import copy
import fnmatch
import hashlib
import json
import threading
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from finegrain.model import Network, error_path, load_network, network_to_data, validate_network
from finegrain.sim.episode import EpisodeSettings

from .runner import execute, resolve, run_study, settings_data
from .spec import SpecError, StudySpec, parse_seeds, read_spec_file, validate_spec
from .stats import paired
from .store import Store, StoreError
from .versions import SHORT, canonical_text, version_id

_STRICT = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)
UNIT_FIELDS = {"gain": ("linear", "tanh"), "bias": ("linear",), "theta": ("threshold",)}
# An identity output is linear with gain 1 and bias 0: tuning either makes it that linear function.
IDENTITY_AS = {"gain": "linear", "bias": "linear"}
MAX_PER_PARAMETER = 500


class Parameter(BaseModel):
    """Links by ``"source pattern -> target pattern"``, or units by a pattern and the output ``field``."""

    model_config = _STRICT

    links: str | None = None
    units: str | None = None
    field: Literal["gain", "bias", "theta"] | None = None
    low: float
    high: float
    shared: bool = True

    @model_validator(mode="after")
    def _one_kind(self) -> Parameter:
        if (self.links is None) == (self.units is None):
            raise ValueError("give links or units, not both")
        if self.links is not None and (self.field is not None or "->" not in self.links):
            raise ValueError("links: 'source pattern -> target pattern' (their weight is tuned; no field)")
        if self.units is not None and self.field is None:
            raise ValueError(f"units: give the output field to tune ({', '.join(UNIT_FIELDS)})")
        if not self.low < self.high:
            raise ValueError(f"low {self.low} must be below high {self.high}")
        return self


class Objective(BaseModel):
    model_config = _STRICT

    seeds: str | list[int]
    difficulties: list[str] = ["default"]
    scenarios: list[str] = ["random"]
    arbitration: Literal["fusion", "priority"] = "fusion"
    collision_penalty: float = Field(default=1.0, ge=0)
    time_weight: float = Field(default=0.0, ge=0, description="per episode, times time_s / max_time")
    settings: dict[str, Any] = {}


class Search(BaseModel):
    model_config = _STRICT

    sampler: Literal["tpe", "cmaes"] = "tpe"
    trials: int = Field(ge=1, le=10_000)
    validation_seeds: str | list[int]
    top: int = Field(default=3, ge=1, le=20, description="the best trials run on the validation seeds")
    seed: int = Field(default=0, ge=0)


class TuneSpec(BaseModel):
    model_config = _STRICT

    name: str = "tune"
    network: str
    parameters: list[Parameter] = Field(min_length=1, max_length=50)
    objective: Objective
    search: Search

    def study_spec(self, networks: list[str], seeds: str | list[int]) -> StudySpec:
        o = self.objective
        return validate_spec({"name": self.name, "networks": networks, "arbitrations": [o.arbitration],
                              "scenarios": o.scenarios, "difficulties": o.difficulties, "seeds": seeds,
                              "settings": o.settings})


def validate_tune_spec(data: Any, source: str | None = None) -> TuneSpec:
    try:
        spec = TuneSpec.model_validate(data)
    except ValidationError as exc:
        raise SpecError([(error_path(e["loc"]), e["msg"].removeprefix("Value error, ")) for e in exc.errors()],
                        source) from None
    for field_, seeds in (("objective.seeds", spec.objective.seeds),
                          ("search.validation_seeds", spec.search.validation_seeds)):
        try:
            parsed = parse_seeds(seeds) if isinstance(seeds, str) else list(seeds)
        except ValueError as exc:
            raise SpecError([(field_, str(exc))], source) from None
        if not parsed:
            raise SpecError([(field_, "no seed given")], source)
    train, valid = (set(parse_seeds(s) if isinstance(s, str) else s)
                    for s in (spec.objective.seeds, spec.search.validation_seeds))
    if train & valid:
        raise SpecError([("search.validation_seeds", f"seed {min(train & valid)} is also a training seed")], source)
    try:
        spec.study_spec(["-"], spec.objective.seeds)
    except SpecError as exc:
        raise SpecError([("objective." + p if p else "objective", m) for p, m in exc.problems], source) from None
    return spec


def load_tune_spec(path: str | Path) -> TuneSpec:
    """The tuning spec in a ``.toml`` or ``.json`` file; errors name the file and the field."""
    return validate_tune_spec(read_spec_file(path), str(path))


# --- the parameters on a network --------------------------------------------------------------------

def _picked(network: Network, p: Parameter, index: int) -> list[int]:
    """Indices (into links or units) of what ``p`` picks; an error names the parameter when it picks nothing."""
    if p.links is not None:
        src, _, dst = (s.strip() for s in p.links.partition("->"))
        picked = [i for i, lk in enumerate(network.links)
                  if fnmatch.fnmatchcase(lk.source, src) and fnmatch.fnmatchcase(lk.target, dst)]
    else:
        assert p.units is not None and p.field is not None
        picked = [i for i, u in enumerate(network.units) if fnmatch.fnmatchcase(u.id, p.units)]
        for i in picked:
            u = network.units[i]
            fn = getattr(getattr(u, "output", None), "fn", None) or "identity"
            if fn not in UNIT_FIELDS[p.field] and not (fn == "identity" and p.field in IDENTITY_AS):
                raise SpecError([(f"parameters[{index}]", f"unit {u.id!r} has output {fn!r}, without {p.field!r} "
                                  f"(only {', '.join(UNIT_FIELDS[p.field])} have it)")])
    if not picked:
        raise SpecError([(f"parameters[{index}]", f"{p.links or p.units!r} picks nothing in {network.name!r}")])
    if len(picked) > MAX_PER_PARAMETER and not p.shared:
        raise SpecError([(f"parameters[{index}]", f"picks {len(picked)} items; unshared, at most "
                          f"{MAX_PER_PARAMETER}")])
    return picked


class Space:
    """The search space of a spec on a network: optuna parameter names, bounds, and what each one sets."""

    def __init__(self, spec: TuneSpec, network: Network):
        self.network = network
        self.names: list[str] = []
        self.bounds: dict[str, tuple[float, float]] = {}
        self.targets: dict[str, list[tuple[str, int, str | None]]] = {}  # name -> (kind, index, field)
        for k, p in enumerate(spec.parameters):
            picked = _picked(network, p, k)
            kind = "links" if p.links is not None else "units"
            groups = [picked] if p.shared else [[i] for i in picked]
            for g in groups:
                if p.shared:
                    name = f"p{k}:{p.links or p.units}" + (f".{p.field}" if p.field else "")
                elif kind == "links":
                    name = f"p{k}:{network.links[g[0]].source} -> {network.links[g[0]].target}"
                else:
                    name = f"p{k}:{network.units[g[0]].id}.{p.field}"
                self.names.append(name)
                self.bounds[name] = (p.low, p.high)
                self.targets[name] = [(kind, i, p.field) for i in g]

    def current(self) -> dict[str, float]:
        """The network's own values, clipped into the bounds (the first trial: the baseline)."""
        out = {}
        for name, targets in self.targets.items():
            kind, i, field_ = targets[0]
            value: Any = self.network.links[i].weight if kind == "links" else None
            if kind == "units":
                output = self.network.units[i].output
                value = getattr(output, field_ or "", None) if output is not None else None
                value = {"gain": 1.0, "bias": 0.0}.get(field_ or "", 0.0) if value is None else value
            low, high = self.bounds[name]
            out[name] = min(high, max(low, float(value)))
        return out

    def apply(self, params: dict[str, float]) -> Network:
        """The network with ``params`` set (a new, validated network; the original is not changed)."""
        data = copy.deepcopy(network_to_data(self.network))
        for name, value in params.items():
            for kind, i, field_ in self.targets[name]:
                if kind == "links":
                    data["links"][i]["weight"] = float(value)
                else:
                    unit = data["units"][i]
                    output = unit.get("output") or {"fn": "identity"}
                    if output["fn"] == "identity":
                        output = {"fn": IDENTITY_AS[field_ or ""]}
                    unit["output"] = {**output, field_: float(value)}
        return validate_network(data)


# --- the search ------------------------------------------------------------------------------------

def episode_score(metrics: dict[str, Any], o: Objective, max_time: float) -> float:
    return (float(bool(metrics["reached_goal"])) - o.collision_penalty * metrics["collisions"]
            - o.time_weight * metrics["time_s"] / max_time)


def evaluate(network: Network, spec: TuneSpec, seeds: list[int], workers: int, backend: str,
             cancel: threading.Event | None = None) -> dict[str, Any]:
    """The objective of ``network`` over ``seeds`` of every training difficulty and scenario."""
    o = spec.objective
    base = replace(EpisodeSettings(**o.settings), arbitration=o.arbitration)
    vid, text = version_id(network), canonical_text(network)
    jobs = [((sc, d, s), (vid, text, settings_data(replace(base, scenario=sc, difficulty=d)), s))
            for sc in o.scenarios for d in o.difficulties for s in seeds]
    results: dict[tuple, dict[str, Any]] = {}
    execute(jobs, lambda key, r: results.__setitem__(key, r), workers, backend, cancel)
    if len(results) < len(jobs):
        raise InterruptedError("the tuning was cancelled")
    errors = [r["error"] for r in results.values() if r["error"]]
    if errors:
        raise RuntimeError(f"an episode failed: {errors[0]}")
    scores = [episode_score(r["metrics"], o, base.max_time) for r in results.values()]
    reached = sum(bool(r["metrics"]["reached_goal"]) for r in results.values())
    return {"objective": sum(scores) / len(scores), "episodes": len(scores), "reached": reached,
            "collisions": sum(r["metrics"]["collisions"] for r in results.values())}


def tune_id(spec: TuneSpec, base_version: str) -> str:
    keyed = {**spec.model_dump(mode="json"), "network": base_version}
    return hashlib.sha256(json.dumps(keyed, sort_keys=True).encode()).hexdigest()[:SHORT]


def _sampler(spec: TuneSpec, seed: int):
    import optuna

    if spec.search.sampler == "cmaes":  # starts at the centre of the bounds (the network as it was is trial 0)
        return optuna.samplers.CmaEsSampler(seed=seed)
    return optuna.samplers.TPESampler(seed=seed)


def run_tune(spec: TuneSpec, store: Store, base: Path | None = None, workers: int = 1, backend: str = "process",
             progress: Callable[[dict[str, Any]], None] | None = None,
             cancel: threading.Event | None = None) -> dict[str, Any]:
    """Search, validate the best few, store the winner as a version and compare it with its parent.
    ``progress`` sees each finished trial: ``{"trial", "objective", "best", "params", "trials"}``."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    base = Path.cwd() if base is None else base
    path = base / spec.network
    if spec.network.endswith(".json") or path.is_file():
        if not path.is_file():
            raise StoreError(f"network: no network file {spec.network!r}")
        parent = store.add_version(load_network(path), message=f"tune {spec.name!r}: {path.name}")
    else:
        parent = store.version(spec.network)
    network = store.network(parent.id)
    space = Space(spec, network)
    tid = tune_id(spec, parent.id)
    study = _optuna_study(store, tid)
    if "result" in study.user_attrs:  # searched and validated before: the same spec and database
        return study.user_attrs["result"]
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        study.tell(t.number, state=optuna.trial.TrialState.FAIL)  # left by an interrupted run: run again
    complete = [t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE]
    study.sampler = _sampler(spec, spec.search.seed + len(study.trials))
    if not study.trials:
        study.enqueue_trial(space.current(), user_attrs={"baseline": True})
    train = parse_seeds(spec.objective.seeds) if isinstance(spec.objective.seeds, str) else spec.objective.seeds
    distributions: dict[str, optuna.distributions.BaseDistribution] = {
        n: optuna.distributions.FloatDistribution(*space.bounds[n]) for n in space.names}
    for _ in range(spec.search.trials - len(complete)):
        if cancel is not None and cancel.is_set():
            break
        trial = study.ask(distributions)
        variant = space.apply(trial.params)
        try:
            result = evaluate(variant, spec, list(train), workers, backend, cancel)
        except BaseException:
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
            raise
        for k, v in result.items():
            trial.set_user_attr(k, v)
        study.tell(trial, result["objective"])
        if progress:
            progress({"trial": trial.number, "objective": result["objective"], "best": study.best_value,
                      "params": trial.params, "trials": spec.search.trials})
    done = [t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE]
    if len(done) < spec.search.trials:
        return {"id": tid, "status": "cancelled", "trials": len(done)}
    result = _validate(spec, store, space, study, parent, tid, base, workers, backend, cancel)
    study.set_user_attr("result", result)
    return result


def _optuna_study(store: Store, tid: str):
    """The tuning's optuna study, in optuna's own tables of the study database (made, or loaded to resume)."""
    import optuna

    if store.read_only:
        raise StoreError(f"{store.path}: the database is read-only; tuning stores its trials there")
    storage = optuna.storages.RDBStorage(f"sqlite:///{store.path.resolve()}",
                                         engine_kwargs={"connect_args": {"timeout": 30}})
    return optuna.create_study(study_name=f"finegrain-tune-{tid}", storage=storage, direction="maximize",
                               load_if_exists=True)


def trial_history(store: Store, tid: str) -> list[dict[str, Any]]:
    """Every finished trial of a tuning, in order, with the best objective so far (for the live plot)."""
    import optuna

    out, best = [], None
    for t in _optuna_study(store, tid).get_trials(deepcopy=False):
        if t.state == optuna.trial.TrialState.COMPLETE and t.value is not None:
            best = t.value if best is None else max(best, t.value)
            out.append({"trial": t.number, "objective": t.value, "best": best, "params": t.params})
    return out


def _validate(spec, store, space, study, parent, tid, base, workers, backend, cancel) -> dict[str, Any]:
    import optuna

    valid = spec.search.validation_seeds
    seeds = parse_seeds(valid) if isinstance(valid, str) else list(valid)
    done = [t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE]
    ranked = sorted(done, key=lambda t: (-t.value, t.number))
    picks, seen = [], set()
    for t in ranked:
        key = tuple(round(t.params[n], 12) for n in space.names)
        if key not in seen:
            seen.add(key)
            picks.append(t)
        if len(picks) == spec.search.top:
            break
    scored = []
    for t in picks:
        result = evaluate(space.apply(t.params), spec, seeds, workers, backend, cancel)
        scored.append((result["objective"], -t.number, t, result))
    _, _, winner, winner_validation = max(scored, key=lambda s: (s[0], s[1]))
    values = ", ".join(f"{n.split(':', 1)[1]} {v:+.3f}" for n, v in winner.params.items())
    version = store.add_version(space.apply(winner.params), f"tuned {spec.name!r} (trial {winner.number}): {values}",
                                parent=parent.id)
    study_id, pairs = None, []
    if version.id != parent.id:  # the network as it was may win: then there is nothing to compare
        compare = resolve(spec.study_spec([parent.id, version.id], valid), store, base)
        run_study(compare, store, workers=workers, backend=backend, cancel=cancel)
        study_id = compare.id
        pairs = [p for p in paired(store.rows(compare.id)) if p["differs_in"] == "network"]
    baseline = next((t for t in done if t.user_attrs.get("baseline")), None)
    return {
        "id": tid, "status": "done", "trials": len(done),
        "baseline": {"objective": baseline.value if baseline else None},
        "best": {"params": winner.params, "objective": winner.value, "trial": winner.number},
        "validation": {"objective": winner_validation["objective"], "study": study_id, "paired": pairs,
                       "candidates": [{"trial": t.number, "objective": o} for o, _, t, _ in scored]},
        "version": version.id, "parent": parent.id, "unchanged": version.id == parent.id,
        "history": [{"trial": t.number, "objective": t.value} for t in sorted(done, key=lambda t: t.number)],
    }
