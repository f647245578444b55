"""The command line: ``finegrain`` (or ``python -m finegrain``) COMMAND ...

Every error a user can cause (a bad file, a bad flag, a bad frame) ends with
one message per problem on standard error, nothing on standard output, and a
non-zero exit status; never a traceback.

Start-up imports nothing heavy (``finegrain.model`` brings numpy and numba): each
command imports what it needs when it runs, and a bench's module is imported only
when that bench runs or its ``--help`` is asked, so ``--help`` and ``--version``
answer at once.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import os
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn, Sequence

from finegrain import __version__, studies_cli
from finegrain.bench import BENCHES
from finegrain.resources import default_network, saves_dir, static_dir

SCHEMA_PATH = static_dir() / "network.schema.json"
# finegrain.model.constants' ARBITRATIONS, DEFAULT_ARBITRATION and ENGINE_BACKENDS, written out: importing
# finegrain.model at start-up costs every command half a second (tests/test_cli.py checks they stay equal).
ARBITRATIONS = ("fusion", "priority")
DEFAULT_ARBITRATION = "fusion"
ENGINE_BACKENDS = ("auto", "numpy", "compiled")


class UsageError(Exception):
    """A problem with what the user asked for; printed as is, exit status 2."""


class Problems(Exception):
    """Problems with a file the user gave, one line each; exit status 1."""

    def __init__(self, lines: list[str]):
        self.lines = lines


def _fail(lines: Sequence[str], status: int = 1) -> int:
    for line in lines:
        print(f"error: {line}", file=sys.stderr)
    return status


def load_network_file(path: str):
    """The network in the file at ``path``, or ``Problems`` naming the file and each field."""
    from finegrain.model import NetworkError, load_network

    try:
        return load_network(path)
    except NetworkError as err:
        raise Problems([f"{path}: {line}" if line else path for line in err.lines()]) from None


def _compile(net, arbitration: str, path: str):
    from finegrain.engine import CompileError, compile_network

    try:
        return compile_network(net, arbitration=arbitration)
    except CompileError as exc:
        raise Problems([f"{path}: {exc}"]) from None


# --- commands ----------------------------------------------------------------------------


def _describe(net, c) -> str:
    n_in = int(c.is_input.sum())
    return (f"{len(net.units)} units ({n_in} input, {len(net.units) - n_in} compute), {len(net.links)} links "
            f"({int(c.back_link.sum())} back), {len(net.groups)} groups, {len(net.behaviors)} behaviors, "
            f"tags {list(c.tag_names)}")


def _read_document(path: str):
    """The parsed JSON of a file and the document it says it is (``format``)."""
    from finegrain.model import NetworkError, parse_json

    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise Problems([f"{path}: cannot read: {exc.strerror}"]) from None
    try:
        data = parse_json(raw)
    except NetworkError as err:
        raise Problems([f"{path}: {line}" for line in err.lines()]) from None
    return data, (data.get("format") if isinstance(data, dict) else None)


def cmd_validate(args: argparse.Namespace) -> int:
    from finegrain.model import Network, NetworkError, validate_model

    data, kind = _read_document(args.file)
    if kind == "finegrain.fragment":
        return _validate_fragment(args, data)
    if args.into:
        raise UsageError(f"--into: {args.file} is a network, not a fragment (format {kind!r})")
    try:
        net = validate_model(Network, data)
    except NetworkError as err:
        raise Problems([f"{args.file}: {line}" if line else args.file for line in err.lines()]) from None
    c = _compile(net, DEFAULT_ARBITRATION, args.file)
    print(f"{args.file}: valid network {net.name or '(unnamed)'!r}: {_describe(net, c)}")
    return 0


_MERGED_ITEM = re.compile(r"\b(behaviors|groups|units|links)\[(\d+)\]")


def _validate_fragment(args: argparse.Namespace, data) -> int:
    """A fragment on its own (its objects), or ``--into`` a network: merged and checked as a whole."""
    from finegrain.model import Fragment, NetworkError, merge_fragment, validate_model

    try:
        frag = validate_model(Fragment, data, what="fragment")
    except NetworkError as err:
        raise Problems([f"{args.file}: {line}" if line else args.file for line in err.lines()]) from None
    name = frag.name or "(unnamed)"
    counts = (f"{len(frag.units)} units, {len(frag.links)} links, {len(frag.groups)} groups, "
              f"{len(frag.behaviors)} behaviors")
    if not args.into:
        own = {u.id for u in frag.units}
        outside = sorted({end for link in frag.links for end in (link.source, link.target)} - own)
        needs = (f"; its links name {len(outside)} units of the network it joins ({', '.join(outside[:5])}"
                 f"{', ...' if len(outside) > 5 else ''}): check them with --into NETWORK" if outside else "")
        print(f"{args.file}: valid fragment {name!r}: {counts}{needs}")
        return 0
    net = load_network_file(args.into)
    sizes = {key: len(getattr(net, key)) for key in ("behaviors", "groups", "units", "links")}
    try:
        merged = merge_fragment(net, frag)
    except NetworkError as err:
        raise Problems([_merged_problem(p, sizes, args.file, args.into) for p in err.problems]) from None
    c = _compile(merged, DEFAULT_ARBITRATION, f"{args.file} into {args.into}")
    print(f"{args.file}: valid fragment {name!r} ({counts}) into {args.into}: merged network: "
          f"{_describe(merged, c)}")
    return 0


def _merged_problem(problem, sizes: dict[str, int], fragment: str, network: str) -> str:
    """A problem of the merged network named in the files it comes from: of a network of 138 units,
    the merged ``units[140]`` is the fragment's ``units[2]``, and ``units[5]`` is the network's."""
    def name(m: re.Match, whose: bool = True) -> str:
        key, index = m.group(1), int(m.group(2))
        if index < sizes[key]:
            return f"{key}[{index}]" + (f" of {network}" if whose else "")
        return f"{key}[{index - sizes[key]}]" + (" of the fragment" if whose else "")

    message = _MERGED_ITEM.sub(name, problem.message)
    m = _MERGED_ITEM.match(problem.path)
    if m is None:
        return f"{fragment} into {network}: {problem.path + ': ' if problem.path else ''}{message}"
    where = fragment if int(m.group(2)) >= sizes[m.group(1)] else network
    return f"{where}: {name(m, whose=False)}{problem.path[m.end():]}: {message}"


def cmd_eval(args: argparse.Namespace) -> int:
    from finegrain.engine.evaluate import evaluate
    from finegrain.model import Frames, NetworkError, parse_json, validate_model

    net = load_network_file(args.network)
    compiled = _compile(net, args.arbitration, args.network)
    try:
        raw = Path(args.frames).read_bytes()
    except OSError as exc:
        raise Problems([f"{args.frames}: cannot read: {exc.strerror}"]) from None
    try:
        frames = validate_model(Frames, parse_json(raw, what="frames file"), what="frames file")
    except NetworkError as err:
        raise Problems([f"{args.frames}: {line}" for line in err.lines()]) from None
    try:
        result = evaluate(compiled, frames)
    except ValueError as exc:
        raise Problems([f"{args.frames}: {exc}"]) from None
    json.dump(result, sys.stdout, separators=(",", ":"))
    sys.stdout.write("\n")
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    from finegrain.model import dump_json_schema

    text = dump_json_schema()
    if args.check:
        current = SCHEMA_PATH.read_text() if SCHEMA_PATH.exists() else ""
        if current != text:
            raise Problems([f"{SCHEMA_PATH} is out of date: run `finegrain schema --write`"])
        print(f"{SCHEMA_PATH} is up to date")
    elif args.write:
        SCHEMA_PATH.write_text(text)
        print(f"wrote {SCHEMA_PATH}")
    else:
        sys.stdout.write(text)
    return 0


def cmd_networks(args: argparse.Namespace) -> int:
    from finegrain.build.shipped import NETWORKS_DIR, shipped_files, stale_files, write_files

    files = shipped_files()
    by_name = {Path(rel).stem: rel for rel in files}  # networks/behaviors/escape.json is "escape"
    for name in args.names:
        if name not in by_name:
            raise UsageError(f"networks build: {name!r} is not a shipped network; they are {', '.join(by_name)}")
    chosen = {by_name[n]: files[by_name[n]] for n in args.names} if args.names else files
    which = ", ".join(f"networks/{rel}" for rel in chosen) if args.names else "every shipped network"
    if args.check:
        stale = stale_files(NETWORKS_DIR, files=chosen)
        if stale:
            raise Problems([f"networks/{rel} differs from what the code generates: run `finegrain networks build`"
                            for rel in stale])
        print(f"{NETWORKS_DIR}: {which} matches the code")
    else:
        written = write_files(NETWORKS_DIR, files=chosen)
        print(f"wrote {', '.join(written)}" if written else f"{which}: up to date")
    return 0


def parse_seeds(text: str) -> list[int]:
    seeds: list[int] = []
    try:
        for part in text.split(","):
            if "-" in part.strip()[1:]:
                lo, hi = part.split("-", 1)
                seeds += list(range(int(lo), int(hi) + 1))
            else:
                seeds.append(int(part))
    except ValueError:
        raise UsageError(f"--seeds: {text!r} is not a list of seeds such as 0-99 or 1,5,9") from None
    if not seeds:
        raise UsageError("--seeds: no seed given")
    return seeds


def _check_world_flags(args: argparse.Namespace) -> None:
    from finegrain.sim.scenarios import world_problems

    if problems := world_problems(args.scenario, args.difficulty):
        raise UsageError("--{}: {}".format(*problems[0]))


def _episode_settings(args: argparse.Namespace, arbitration: str):
    from finegrain.sim.episode import EpisodeSettings

    _check_world_flags(args)
    if not args.max_time > 0:
        raise UsageError("--max-time must be a positive number of seconds")
    return EpisodeSettings(scenario=args.scenario, difficulty=args.difficulty, arbitration=arbitration,
                           max_time=args.max_time, steps_per_tick=args.steps_per_tick, gradient=args.gradient,
                           faults=_faults(args.faults) if args.faults else None, map=args.map)


def _faults(path: str):
    """The faults of a JSON file (``finegrain/sim/faults.py``'s ``Faults``); each problem names its field."""
    from pydantic import ValidationError

    from finegrain.model import NetworkError, parse_json
    from finegrain.sim.faults import Faults

    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise Problems([f"{path}: cannot read: {exc.strerror}"]) from None
    try:
        return Faults.model_validate(parse_json(raw, what="faults file"))
    except NetworkError as err:
        raise Problems([f"{path}: {line}" for line in err.lines()]) from None
    except ValidationError as err:
        raise Problems([f"{path}: {'.'.join(map(str, e['loc'])) or '(file)'}: {e['msg']}" for e in err.errors()]) \
            from None


def _episode(args: argparse.Namespace, arbitration: str):
    """The env and the network controller for these flags."""
    from finegrain.sim.controller import NetworkMismatch, network_episode

    settings = _episode_settings(args, arbitration)
    net = load_network_file(args.network)
    try:
        return network_episode(net, settings)
    except NetworkMismatch as exc:
        raise UsageError(f"{args.network}: {exc}") from None
    except ValueError as exc:  # faults naming rays that the network's fan lacks
        raise UsageError(f"--faults: {exc}") from None


def use_engine(args: argparse.Namespace) -> str:
    """Make ``--engine`` the backend of every engine this command (and its worker processes) makes;
    return the one that runs."""
    from finegrain.engine import BACKEND_VARIABLE, EngineError, resolve_backend

    try:
        used = resolve_backend(args.engine)
    except EngineError as exc:
        raise UsageError(f"--engine: {exc}") from None
    os.environ[BACKEND_VARIABLE] = args.engine
    return used


def cmd_run(args: argparse.Namespace) -> int:
    import numpy as np

    use_engine(args)
    from finegrain.sim.episode import run_episode

    env, controller = _episode(args, args.arbitration)
    trace: list = []
    max_speed = env.vehicle.max_speed

    def record() -> None:
        # What drove the vehicle this tick: the network's chosen turn and its SPEED times the maximum speed.
        x, y, a = env.pose
        turn, speed = controller.last_action
        trace.append((env.tick, env.metrics.time_s, x, y, a, turn * 180.0, speed * max_speed,
                      float(env.observation()["vmt_new"]), controller.engine.outputs))

    result = run_episode(env, controller, args.seed, on_step=record if args.trace else None)
    if args.trace:
        from finegrain.sim.trace import TRACE_COLUMNS, write_trace

        path = Path(args.trace)
        table = np.array([row[:-1] for row in trace])
        write_trace(path, "csv" if path.suffix == ".csv" else "npz",
                    {c: table[:, k] for k, c in enumerate(TRACE_COLUMNS)}, list(controller.compiled.unit_ids),
                    np.array([row[-1] for row in trace]))
    if args.json:
        print(json.dumps(result))
    else:
        print(f"seed {args.seed} on {env.terrain.name} ({args.arbitration}): {result['end']} after "
              f"{result['time_s']} s, path {result['path_length_m']} m, collisions {result['collisions']}, "
              f"min clearance {result['min_clearance_m']} m, mean speed {result['mean_speed_mps']} m/s, "
              f"{result['vmt_count']} VMTs")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from finegrain.model.constants import ARBITRATIONS
    from finegrain.sim import sweep as sw

    use_engine(args)
    seeds = parse_seeds(args.seeds)
    arbitrations = [a.strip() for a in args.arbitration.split(",")]
    for a in arbitrations:
        if a not in ARBITRATIONS:
            raise UsageError(f"--arbitration: {a!r} is not one of {', '.join(ARBITRATIONS)}")
        if not args.policy:
            _episode(args, a)  # fails fast on a network the vehicle cannot drive
    if args.policy:
        try:
            sw.load_policy(args.policy)  # fails fast on a policy that cannot be imported
        except ValueError as exc:
            raise UsageError(f"--policy: {exc}") from None
    if args.workers < 1:
        raise UsageError("--workers must be at least 1")
    settings = _episode_settings(args, arbitrations[0])
    out = Path(args.out)
    try:  # before the first episode: a path that cannot be written fails now, not after the work
        log, done = sw.open_results(out, args.network, settings, resume=args.resume)
    except OSError as exc:
        raise UsageError(f"--out: cannot write {out}: {exc.strerror or exc}") from None
    except sw.ResultsError as exc:
        raise UsageError(f"--resume: {exc}") from None
    skip = {(r["arbitration"], r["seed"]) for r in done}
    total = sum(1 for a in arbitrations for seed in seeds if (a, seed) not in skip)
    if done:
        print(f"resuming {out}: {len(done)} rows done, {total} episodes to run")
    from tqdm import tqdm

    def finished(row: dict) -> None:
        log.write(row)
        bar.update(1)

    with log, tqdm(total=total, desc="episodes", unit="ep", disable=args.quiet) as bar:
        try:
            new = sw.sweep(args.network, settings, seeds, arbitrations, workers=args.workers, backend=args.backend,
                           ray_address=args.ray_address, progress=finished, skip=skip,
                           policy=args.policy)
        except KeyboardInterrupt:
            print(f"interrupted: the finished episodes are in {out}; add --resume to run the rest", file=sys.stderr)
            raise
    rows = sw.sort_rows(done + new, arbitrations)
    sw.write_csv(rows, out)  # the same rows, in order
    print(f"wrote {len(rows)} rows to {out}")
    print(f"{'network':<20} {'arbitration':<11} {'episodes':>8} {'success':>8} {'95 % interval':>14} "
          f"{'w/ coll.':>8} {'median t':>9} {'median path':>11} {'/shortest':>9} {'open still':>10}  ends")
    for s_ in sw.summarize(rows):
        lo, hi = s_['success_ci95']
        print(f"{s_['network']:<20} {s_['arbitration']:<11} {s_['episodes']:>8} {s_['success_rate'] * 100:>7.1f}% "
              f"{lo * 100:>6.1f}-{hi * 100:>5.1f}% {s_['with_collisions']:>8} {s_['median_time_s']:>8.1f}s "
              f"{s_['median_path_m']:>10.1f}m {s_['median_path_ratio']:>9.2f} {s_['max_open_standstill_s']:>9.1f}s  "
              f"{s_['ends']}")
    for row in new:
        if row["error"]:
            print(f"error: seed {row['seed']} ({row['arbitration']}): {row['error']}", file=sys.stderr)
    png = out.with_suffix(".png")
    try:
        sw.plot(rows, png)
    except OSError as exc:
        return _fail([f"{png}: cannot write the plot: {exc.strerror or exc} (the rows are in {out})"])
    print(f"plot: {png}")
    return 0


def _resume(network_path: str, autosave: Path, network):
    """(what to say, the network ``--network`` gave, the autosaved network) when the autosave of ``--network`` is
    newer than its file and differs from it; None otherwise (an autosave that does not load is said and left)."""
    import time

    from finegrain.model import NetworkError, load_network

    source = Path(network_path)
    if not autosave.exists() or (source.exists() and autosave.stat().st_mtime <= source.stat().st_mtime):
        return None
    try:
        saved = load_network(autosave)
    except NetworkError as err:
        print(f"finegrain: {autosave}: not resumed: {'; '.join(err.lines()[:3])}", file=sys.stderr, flush=True)
        return None
    if saved == network:
        return None
    when = time.strftime("%Y-%m-%d %H:%M", time.localtime(autosave.stat().st_mtime))
    return (f"resumed from the autosave {autosave} ({when}), newer than {network_path}; "
            "start with --fresh to ignore it", network, saved)


def cmd_serve(args: argparse.Namespace) -> int:
    from finegrain.server import serve

    _check_world_flags(args)
    for flag, port in (("--port", args.port), ("--viser-port", args.viser_port)):
        if not 0 < port < 65536:
            raise UsageError(f"{flag}: {port} is not a port number")
    if not 0 < args.max_body_mb <= 1024:
        raise UsageError(f"--max-body-mb: expected a size from 0 to 1024 MB, got {args.max_body_mb}")
    if not 0 < args.record_minutes <= 24 * 60:
        raise UsageError(f"--record-minutes: expected simulated minutes from 0 to 1440, got {args.record_minutes}")
    if args.autosave_every < 0:
        raise UsageError(f"--autosave-every: expected 0 (off) or a number of changes, got {args.autosave_every}")
    from finegrain.api.security import Access
    from finegrain.model import NetworkStore, StoreError, load_or_recover

    autosave = f"autosave/{Path(args.network).stem}.json"
    try:
        autosave_path = NetworkStore(args.networks_dir).resolve(autosave)
    except StoreError as exc:
        raise UsageError(f"--network: cannot autosave it: {exc}") from None
    network, notes = load_or_recover(args.network)
    for line in notes:  # the server starts anyway: on the backup, or an empty network
        print(f"finegrain: {line}", file=sys.stderr, flush=True)
    resumed = None if args.fresh else _resume(args.network, autosave_path, network)
    if resumed is not None:
        print(f"finegrain: {resumed[0]}", file=sys.stderr, flush=True)
        network = resumed[2]
    database = _open_database(args)
    use_engine(args)
    from finegrain.runtime.runtime import live_backend

    print(f"finegrain: engine backend {live_backend()} (--engine {args.engine})", flush=True)
    access = Access.for_host(args.host, tuple(args.allowed_host), int(args.max_body_mb * 1024 * 1024))
    try:
        serve(network, seed=args.seed, scenario=args.scenario, difficulty=args.difficulty, host=args.host,
              port=args.port, viser_port=args.viser_port, networks_dir=args.networks_dir, autosave_name=autosave,
              autosave_every=args.autosave_every, access=access, record_minutes=args.record_minutes,
              resumed=None if resumed is None else resumed[:2], database=database)
    except OSError as exc:  # a port in use, an address not of this machine
        return _fail([str(exc)])
    return 0


def _open_database(args: argparse.Namespace):
    """The versions and studies database of ``serve`` (``--db``, else beside the networks folder)."""
    from finegrain.studies.store import DB_NAME, Store
    from finegrain.studies.store import StoreError as DatabaseError

    try:
        database = Store(args.db or Path(args.networks_dir).parent / DB_NAME)
    except DatabaseError as exc:
        raise UsageError(f"--db: {exc}") from None
    if database.read_only:
        print(f"finegrain: {database.path} is read-only: versions and studies can be read, not added",
              file=sys.stderr, flush=True)
    return database


# --- parser ------------------------------------------------------------------------------


class _Parser(argparse.ArgumentParser):
    """One line and exit 2 on a bad flag; with ``fill``, the arguments are added when the parser is first
    used (parsing or help): a bench's module, and what it imports, is loaded only then."""

    def __init__(self, *args: Any, fill: Callable[[_Parser], None] | None = None, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self._fill = fill

    def filled(self) -> _Parser:
        if self._fill is not None:
            fill, self._fill = self._fill, None
            fill(self)
        return self

    def parse_known_args(self, *args: Any, **kwargs: Any) -> Any:  # how a subcommand's parser is run
        self.filled()
        return super().parse_known_args(*args, **kwargs)

    def format_help(self) -> str:
        self.filled()
        return super().format_help()

    def error(self, message: str) -> NoReturn:  # one line and exit 2, as argparse does, without usage noise
        self.exit(2, f"error: {self.prog}: {message}\n")


def engine_flag(p: argparse.ArgumentParser, extra: str = "") -> None:
    p.add_argument("--engine", choices=ENGINE_BACKENDS, default="auto",
                   help="engine backend: compiled (numba), numpy, or auto (compiled when numba imports)"
                        + (f"; {extra}" if extra else ""))


def _subcommands(p: argparse.ArgumentParser, dest: str, what: str) -> Any:
    return p.add_subparsers(dest=dest, required=True, metavar=dest.upper(), parser_class=_Parser,
                            help=f"{what}; `{p.prog} {dest.upper()} --help` tells its flags")


def _command(sub: Any, name: str, help: str, **kwargs: Any) -> _Parser:
    """A command's parser: its line in its parent's help also heads its own ``--help``."""
    return sub.add_parser(name, help=help, description=help, **kwargs)


def _add_validate(sub: Any) -> None:
    v = _command(sub, "validate", "check a network or fragment file against format v1")
    v.add_argument("file", help="a network file, or a fragment (format finegrain.fragment)")
    v.add_argument("--into", metavar="NETWORK", help="check the fragment merged into this network file")
    v.set_defaults(run=cmd_validate)


def _add_eval(sub: Any) -> None:
    e = _command(sub, "eval", "run frames of inputs through a network offline; print every step as JSON")
    e.add_argument("network", help="the network file")
    e.add_argument("--frames", required=True, help="JSON file {\"frames\": [{\"inputs\": {...}, \"steps\": N}]}")
    e.add_argument("--arbitration", choices=ARBITRATIONS, default=DEFAULT_ARBITRATION,
                   help="fusion (as the network is written) or priority (the subsumption baseline)")
    e.set_defaults(run=cmd_eval)


def _add_schema(sub: Any) -> None:
    s = _command(sub, "schema", "print the JSON Schema of format v1 (or --write / --check the static copy)")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--write", action="store_true",
                   help=f"write it to {SCHEMA_PATH.relative_to(SCHEMA_PATH.parent.parent)}")
    g.add_argument("--check", action="store_true", help="fail if the static copy differs from the models")
    s.set_defaults(run=cmd_schema)


def _add_networks(sub: Any) -> None:
    n = _command(sub, "networks", "the shipped networks in networks/, generated from code")
    b = _command(_subcommands(n, "action", "what to do with them"), "build",
                 "regenerate the shipped networks (or --check them)")
    b.add_argument("names", nargs="*", metavar="NAME",
                   help="only these, by file name without .json (for example paper escape; default: all)")
    b.add_argument("--check", action="store_true", help="fail if a shipped file differs from what the code generates")
    b.set_defaults(run=cmd_networks)


def _world_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--network", default=str(default_network()), help="the network file (default: the shipped "
                                                                     "paper.json)")
    p.add_argument("--scenario", default="random", help="a named scenario (default: random terrain)")
    p.add_argument("--difficulty", default="default", help="easy, default or hard")


def _episode_flags(p: argparse.ArgumentParser) -> None:
    _world_flags(p)
    p.add_argument("--max-time", type=float, default=300.0, help="seconds of simulated time (default 300)")
    p.add_argument("--steps-per-tick", type=int, default=None,
                   help="network steps per control tick (default: settle every tick)")
    p.add_argument("--gradient", choices=["direction", "per_heading"], default="direction",
                   help="GRADIENT FIELD inputs: agreement with the field's direction, or each heading's "
                        "own decrease of cost-to-go (the paper's planned improvement)")
    p.add_argument("--faults", metavar="FILE.json", default=None,
                   help="inject faults (dead, stuck, noisy rays; lost or delayed VMTs; a faulty motor): "
                        "a JSON object of the fields of GET /api/sim/faults")
    p.add_argument("--map", choices=["learn", "static", "full"], default="learn",  # finegrain.sim.env.MAPS
                   help="the planner's map: learn (obstacles the VMT sees enter it and the gradient field is "
                        "recomputed; the default), static (the known obstacles only) or full (a diagnostic: "
                        "every obstacle, known or not, from the start)")
    engine_flag(p)


def _add_run(sub: Any) -> None:
    r = _command(sub, "run", "one headless episode of the vehicle; prints its metrics")
    _episode_flags(r)
    r.add_argument("--seed", type=int, default=0, help="the episode's seed: its terrain, start and goal")
    r.add_argument("--arbitration", choices=ARBITRATIONS, default=DEFAULT_ARBITRATION,
                   help="fusion (the paper's votes summed) or priority (the subsumption baseline)")
    r.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    r.add_argument("--trace", help="write per tick the trajectory, the commands (turn_cmd_deg, speed_cmd_mps) "
                                   "and every unit's output (.npz, or .csv)")
    r.set_defaults(run=cmd_run)


def _add_sweep(sub: Any) -> None:
    w = _command(sub, "sweep", "many episodes in parallel; CSV, summary table and plot")
    _episode_flags(w)
    w.add_argument("--seeds", default="0-99", help="for example 0-99 or 1,5,9 (default 0-99)")
    w.add_argument("--arbitration", default=DEFAULT_ARBITRATION, help="fusion, priority or fusion,priority")
    w.add_argument("--workers", type=int, default=2, help="episodes run at once (default 2)")
    w.add_argument("--backend", choices=["process", "ray"], default="process",
                   help="where the workers run: processes of this machine, or Ray (pip install -e \".[cluster]\")")
    w.add_argument("--ray-address", default=None, help="join this Ray cluster (default: a local Ray)")
    w.add_argument("--policy", default=None, metavar="MODULE:CALLABLE",
                   help="drive with this policy instead of the network: a factory called with the env, returning "
                        "an object with act(obs) (and optionally reset()), e.g. finegrain.sim.controller:random_policy")
    w.add_argument("--out", default="results.csv", help="the CSV (its folder is made); the plot goes beside it (.png)")
    w.add_argument("--resume", action="store_true",
                   help="keep the rows already in --out and run only the seeds (per arbitration) not there yet")
    w.add_argument("--quiet", action="store_true", help="no progress bar")
    w.set_defaults(run=cmd_sweep)


def _add_serve(sub: Any) -> None:
    sv = _command(sub, "serve", "the live server: runtime, viser UI and REST API")
    _world_flags(sv)
    sv.add_argument("--seed", type=int, default=0, help="the seed of the first episode (its terrain, start and goal)")
    sv.add_argument("--host", default="127.0.0.1", help="both servers listen here (default: this machine only)")
    sv.add_argument("--port", type=int, default=8000, help="REST API and landing page (default 8000)")
    sv.add_argument("--viser-port", type=int, default=8080, help="the viser UI (default 8080)")
    sv.add_argument("--networks-dir", default=str(saves_dir()),
                    help="the folder saves go to (POST /api/network/save, the UI's Save); autosaves go to its "
                         "autosave/ (default: ./networks if there is one, else ~/.local/share/finegrain/networks)")
    sv.add_argument("--autosave-every", type=int, default=5,
                    help="save the running network every N changes (0: off; default 5)")
    sv.add_argument("--fresh", action="store_true",
                    help="start on --network even when its autosave is newer (by default the server resumes from it)")
    sv.add_argument("--max-body-mb", type=float, default=5.0,
                    help="largest request body or upload (413 above; default 5)")
    sv.add_argument("--record-minutes", type=float, default=10.0,
                    help="how much simulated time the recording keeps (the timeline, GET /api/recording; default 10)")
    sv.add_argument("--allowed-host", action="append", default=[],
                    help="another Host name the servers answer to (repeatable; loopback names always are)")
    sv.add_argument("--db", default=None, metavar="FILE.db",
                    help="the versions and studies database (default: finegrain.db beside --networks-dir)")
    engine_flag(sv)
    sv.set_defaults(run=cmd_serve)


def _bench_summary(name: str) -> str:
    """The first line of the bench's docstring, read without importing its module (``--help`` stays light):
    a docstring starting "``finegrain bench engine``: one engine step against ..." gives "one engine step
    against ..."."""
    import ast

    spec = importlib.util.find_spec(f"finegrain.bench.{name}")
    doc = ast.get_docstring(ast.parse(Path(spec.origin).read_bytes())) if spec and spec.origin else None
    return re.sub(r"^``[^`]*``:\s*", "", (doc or "").split("\n", 1)[0]).rstrip(".")


def _fill_bench(name: str, p: _Parser) -> None:
    module = importlib.import_module(f"finegrain.bench.{name}")
    p.description = module.__doc__
    module.add_arguments(p)
    p.set_defaults(run=module.main)


def _fill_benches(b: _Parser) -> None:
    benches = _subcommands(b, "bench", "the benchmark")
    for name in BENCHES:
        benches.add_parser(name, help=_bench_summary(name), formatter_class=argparse.RawDescriptionHelpFormatter,
                           fill=lambda p, name=name: _fill_bench(name, p))


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="finegrain", description="Fine-grained behavior networks for mobile robots "
                                              "(Rosenblatt & Payton 1989).")
    p.add_argument("--version", action="version", version=f"finegrain {__version__}",
                   help="print the version of finegrain and exit")
    sub = _subcommands(p, "command", "the command")
    for add in (_add_serve, _add_run, _add_sweep, _add_validate, _add_eval, _add_networks, _add_schema):
        add(sub)
    for add_studies in (studies_cli.add_versions, studies_cli.add_study, studies_cli.add_suite, studies_cli.add_tune,
                        studies_cli.add_compare):
        add_studies(_command, _subcommands, sub)
    _command(sub, "bench", f"benchmarks: {', '.join(BENCHES)}", fill=_fill_benches)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except Problems as err:
        return _fail(err.lines)
    except (UsageError, studies_cli.CommandError) as err:
        return _fail([str(err)], status=2)
    except KeyboardInterrupt:
        return 130
