"""The command line: ``python -m app`` (or ``finegrain``) COMMAND ...

Every error a user can cause (a bad file, a bad flag, a bad frame) ends with
one message per problem on standard error, nothing on standard output, and a
non-zero exit status; never a traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from pathlib import Path
from typing import NoReturn, Sequence

from finegrain.model import (
    Fragment,
    Frames,
    Network,
    NetworkError,
    dump_json_schema,
    load_network,
    merge_fragment,
    parse_json,
    validate_model,
)
from finegrain.model.constants import ARBITRATIONS, DEFAULT_ARBITRATION, ENGINE_BACKENDS
from finegrain.resources import default_network, saves_dir, static_dir

SCHEMA_PATH = static_dir() / "network.schema.json"


class UsageError(Exception):
    """A problem with what the user asked for; printed as is, exit status 2."""


def _fail(lines: Sequence[str], status: int = 1) -> int:
    for line in lines:
        print(f"error: {line}", file=sys.stderr)
    return status


def _load(path: str):
    try:
        return load_network(path)
    except NetworkError as err:
        raise _Problems([f"{path}: {line}" if line else path for line in err.lines()]) from None


class _Problems(Exception):
    def __init__(self, lines: list[str]):
        self.lines = lines


def _compile(net, arbitration: str, path: str):
    from finegrain.engine import CompileError, compile_network

    try:
        return compile_network(net, arbitration=arbitration)
    except CompileError as exc:
        raise _Problems([f"{path}: {exc}"]) from None


# --- commands ----------------------------------------------------------------------------


def _describe(net, c) -> str:
    n_in = int(c.is_input.sum())
    return (f"{len(net.units)} units ({n_in} input, {len(net.units) - n_in} compute), {len(net.links)} links "
            f"({int(c.back_link.sum())} back), {len(net.groups)} groups, {len(net.behaviors)} behaviors, "
            f"tags {list(c.tag_names)}")


def _read_document(path: str):
    """The parsed JSON of a file and the document it says it is (``format``)."""
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise _Problems([f"{path}: cannot read: {exc.strerror}"]) from None
    try:
        data = parse_json(raw)
    except NetworkError as err:
        raise _Problems([f"{path}: {line}" for line in err.lines()]) from None
    return data, (data.get("format") if isinstance(data, dict) else None)


def cmd_validate(args: argparse.Namespace) -> int:
    data, kind = _read_document(args.file)
    if kind == "finegrain.fragment":
        return _validate_fragment(args, data)
    if args.into:
        raise UsageError(f"--into: {args.file} is a network, not a fragment (format {kind!r})")
    try:
        net = validate_model(Network, data)
    except NetworkError as err:
        raise _Problems([f"{args.file}: {line}" if line else args.file for line in err.lines()]) from None
    c = _compile(net, DEFAULT_ARBITRATION, args.file)
    print(f"{args.file}: valid network {net.name or '(unnamed)'!r}: {_describe(net, c)}")
    return 0


_MERGED_ITEM = re.compile(r"\b(behaviors|groups|units|links)\[(\d+)\]")


def _validate_fragment(args: argparse.Namespace, data) -> int:
    """A fragment on its own (its objects), or ``--into`` a network: merged and checked as a whole."""
    try:
        frag = validate_model(Fragment, data, what="fragment")
    except NetworkError as err:
        raise _Problems([f"{args.file}: {line}" if line else args.file for line in err.lines()]) from None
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
    net = _load(args.into)
    sizes = {key: len(getattr(net, key)) for key in ("behaviors", "groups", "units", "links")}
    try:
        merged = merge_fragment(net, frag)
    except NetworkError as err:
        raise _Problems([_merged_problem(p, sizes, args.file, args.into) for p in err.problems]) from None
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

    net = _load(args.network)
    compiled = _compile(net, args.arbitration, args.network)
    try:
        raw = Path(args.frames).read_bytes()
    except OSError as exc:
        raise _Problems([f"{args.frames}: cannot read: {exc.strerror}"]) from None
    try:
        frames = validate_model(Frames, parse_json(raw, what="frames file"), what="frames file")
    except NetworkError as err:
        raise _Problems([f"{args.frames}: {line}" for line in err.lines()]) from None
    try:
        result = evaluate(compiled, frames)
    except ValueError as exc:
        raise _Problems([f"{args.frames}: {exc}"]) from None
    json.dump(result, sys.stdout, separators=(",", ":"))
    sys.stdout.write("\n")
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    text = dump_json_schema()
    if args.check:
        current = SCHEMA_PATH.read_text() if SCHEMA_PATH.exists() else ""
        if current != text:
            raise _Problems([f"{SCHEMA_PATH} is out of date: run `python -m app schema --write`"])
        print(f"{SCHEMA_PATH} is up to date")
    elif args.write:
        SCHEMA_PATH.write_text(text)
        print(f"wrote {SCHEMA_PATH}")
    else:
        sys.stdout.write(text)
    return 0


def cmd_networks(args: argparse.Namespace) -> int:
    from finegrain.build.shipped import NETWORKS_DIR, stale_files, write_files

    if args.check:
        stale = stale_files()
        if stale:
            raise _Problems([f"networks/{rel} differs from what the code generates: run `python -m app networks build`"
                             for rel in stale])
        print(f"{NETWORKS_DIR}: every shipped network matches the code")
    else:
        written = write_files()
        print(f"wrote {', '.join(written)}" if written else "networks/ is up to date")
    return 0


def _parse_seeds(text: str) -> list[int]:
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

    from finegrain.sim.faults import Faults

    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise _Problems([f"{path}: cannot read: {exc.strerror}"]) from None
    try:
        return Faults.model_validate(parse_json(raw, what="faults file"))
    except NetworkError as err:
        raise _Problems([f"{path}: {line}" for line in err.lines()]) from None
    except ValidationError as err:
        raise _Problems([f"{path}: {'.'.join(map(str, e['loc'])) or '(file)'}: {e['msg']}" for e in err.errors()]) \
            from None


def _episode(args: argparse.Namespace, arbitration: str):
    """The env and the network controller for these flags."""
    from finegrain.sim.controller import NetworkMismatch, network_episode

    settings = _episode_settings(args, arbitration)
    net = _load(args.network)
    try:
        return network_episode(net, settings)
    except NetworkMismatch as exc:
        raise UsageError(f"{args.network}: {exc}") from None
    except ValueError as exc:  # faults naming rays that the network's fan lacks
        raise UsageError(f"--faults: {exc}") from None


def _use_engine(args: argparse.Namespace) -> str:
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

    _use_engine(args)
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
    from finegrain.sim import sweep as sw

    _use_engine(args)
    seeds = _parse_seeds(args.seeds)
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
    _use_engine(args)
    from finegrain.runtime.runtime import live_backend

    print(f"finegrain: engine backend {live_backend()} (--engine {args.engine}; the live server runs numpy unless "
          "--engine compiled: clamps and explanations need it)", flush=True)
    access = Access.for_host(args.host, tuple(args.allowed_host), int(args.max_body_mb * 1024 * 1024))
    try:
        serve(network, seed=args.seed, scenario=args.scenario, difficulty=args.difficulty, host=args.host,
              port=args.port, viser_port=args.viser_port, networks_dir=args.networks_dir, autosave_name=autosave,
              autosave_every=args.autosave_every, access=access, record_minutes=args.record_minutes,
              resumed=None if resumed is None else resumed[:2])
    except OSError as exc:  # a port in use, an address not of this machine
        return _fail([str(exc)])
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    if args.target in ("serve", "ui", "soak"):
        import importlib

        if args.target == "ui" and args.browser:
            from finegrain.bench import ui_browser

            row = ui_browser.measure(seconds=8.0 if args.seconds is None else args.seconds)
            print(json.dumps(row, indent=2) if args.json else ui_browser.format(row))
            return 0
        bench_timed = importlib.import_module(f"finegrain.bench.{args.target}")
        seconds = {"serve": 20.0, "ui": 10.0, "soak": 120.0}[args.target] if args.seconds is None else args.seconds
        if not seconds > 0:
            raise UsageError("--seconds must be positive")
        result = bench_timed.run(seconds=seconds)
        print(json.dumps(result, indent=2) if args.json else bench_timed.format(result))
        return 0
    if args.target == "record":
        from finegrain.bench import record as bench_record

        result = bench_record.run()
        print(json.dumps(result, indent=2) if args.json else bench_record.format(result))
        return 0
    if args.target == "sim":
        from finegrain.bench import sim as bench_sim

        # Both backends side by side (where numba imports), unless --engine names one.
        used = _use_engine(args)
        backends = bench_sim.BACKENDS if args.engine == "auto" and used == "compiled" else (used,)
        if args.repeat < 1:
            raise UsageError("--repeat must be at least 1")
        result = bench_sim.run(_parse_seeds(args.seeds or "0-4"), backends=backends, repeat=args.repeat)
        print(json.dumps(result, indent=2) if args.json else bench_sim.format(result))
        return 0
    if args.target == "engine":
        from finegrain.bench import engine as bench

        # Both backends side by side, unless --engine names one.
        backends = bench.BACKENDS if args.engine == "auto" else (_use_engine(args),)
        if args.network:
            if args.sizes is not None:
                raise UsageError("--network and --sizes: give one of them")
            _load(args.network)  # a clear error for a bad file, before any timing
            show = None if args.json else (lambda row: print(bench.format_file_row(row), flush=True))
            if show:
                print("engine step and settle after fresh random inputs vs. CSR weighted sum (medians)")
            result = bench.run_file(args.network, seed=args.seed, backends=backends, progress=show)
            if args.json:
                print(json.dumps(result, indent=2))
            return 0
        sizes = bench.SIZES if args.sizes is None else tuple(_parse_size(s) for s in args.sizes.split(","))
        if args.json:
            result = bench.run(sizes=sizes, seed=args.seed, backends=backends)
            print(json.dumps(result, indent=2))
        else:
            print("engine step vs. CSR weighted sum on the same links (medians)")
            bench.run(sizes=sizes, seed=args.seed, backends=backends,
                      progress=lambda row: print(bench.format_row(row), flush=True))
        return 0
    _use_engine(args)
    raise UsageError(f"unknown benchmark {args.target!r}")


def _parse_size(text: str) -> tuple[int, int]:
    try:
        units, links = text.split("/")
        size = int(units), int(links)
    except ValueError:
        raise UsageError(f"--sizes: {text!r} is not UNITS/LINKS (for example 400/2000)") from None
    if size[0] < 2 or size[1] < 1:
        raise UsageError(f"--sizes: {text!r} needs at least 2 units and 1 link")
    return size


# --- parser ------------------------------------------------------------------------------


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line and exit 2, as argparse does, without usage noise
        self.exit(2, f"error: {self.prog}: {message}\n")


def _engine_flag(p: argparse.ArgumentParser, extra: str = "") -> None:
    p.add_argument("--engine", choices=ENGINE_BACKENDS, default="auto",
                   help="engine backend: compiled (numba), numpy, or auto (compiled when numba imports)"
                        + (f"; {extra}" if extra else ""))


def build_parser() -> argparse.ArgumentParser:  # long: one parser of every command (the cli issue splits it)
    p = _Parser(prog="python -m app", description="Fine-grained behavior networks for mobile robots.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    v = sub.add_parser("validate", help="check a network or fragment file against format v1")
    v.add_argument("file", help="a network file, or a fragment (format finegrain.fragment)")
    v.add_argument("--into", metavar="NETWORK", help="check the fragment merged into this network file")
    v.set_defaults(run=cmd_validate)

    e = sub.add_parser("eval", help="run frames of inputs through a network offline; print every step as JSON")
    e.add_argument("network")
    e.add_argument("--frames", required=True, help="JSON file {\"frames\": [{\"inputs\": {...}, \"steps\": N}]}")
    e.add_argument("--arbitration", choices=ARBITRATIONS, default=DEFAULT_ARBITRATION,
                   help="fusion (as the network is written) or priority (the subsumption baseline)")
    e.set_defaults(run=cmd_eval)

    s = sub.add_parser("schema", help="print the JSON Schema of format v1 (or --write / --check the static copy)")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--write", action="store_true",
                   help=f"write it to {SCHEMA_PATH.relative_to(SCHEMA_PATH.parent.parent)}")
    g.add_argument("--check", action="store_true", help="fail if the static copy differs from the models")
    s.set_defaults(run=cmd_schema)

    n = sub.add_parser("networks", help="regenerate the shipped networks in networks/ from code (or --check them)")
    n.add_argument("action", choices=["build"])
    n.add_argument("--check", action="store_true", help="fail if a shipped file differs from what the code generates")
    n.set_defaults(run=cmd_networks)

    def episode_flags(p: argparse.ArgumentParser) -> None:
        p.add_argument("--network", default=str(default_network()), help="default: the shipped paper.json")
        p.add_argument("--scenario", default="random", help="a named scenario (default: random terrain)")
        p.add_argument("--difficulty", default="default", help="easy, default or hard")
        p.add_argument("--max-time", type=float, default=300.0, help="seconds of simulated time")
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

    r = sub.add_parser("run", help="one headless episode of the vehicle; prints its metrics")
    episode_flags(r)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--arbitration", choices=ARBITRATIONS, default=DEFAULT_ARBITRATION)
    r.add_argument("--json", action="store_true")
    r.add_argument("--trace", help="write per tick the trajectory, the commands (turn_cmd_deg, speed_cmd_mps) "
                                   "and every unit's output (.npz, or .csv)")
    _engine_flag(r)
    r.set_defaults(run=cmd_run)

    w = sub.add_parser("sweep", help="many episodes in parallel; CSV, summary table and plot")
    episode_flags(w)
    w.add_argument("--seeds", default="0-99", help="for example 0-99 or 1,5,9")
    w.add_argument("--arbitration", default=DEFAULT_ARBITRATION, help="fusion, priority or fusion,priority")
    w.add_argument("--workers", type=int, default=2)
    w.add_argument("--backend", choices=["process", "ray"], default="process")
    w.add_argument("--ray-address", default=None, help="join this Ray cluster (default: a local Ray)")
    w.add_argument("--policy", default=None, metavar="MODULE:CALLABLE",
                   help="drive with this policy instead of the network: a factory called with the env, returning "
                        "an object with act(obs) (and optionally reset()), e.g. finegrain.sim.controller:random_policy")
    w.add_argument("--out", default="results.csv", help="the CSV (its folder is made); the plot goes beside it (.png)")
    w.add_argument("--resume", action="store_true",
                   help="keep the rows already in --out and run only the seeds (per arbitration) not there yet")
    w.add_argument("--quiet", action="store_true", help="no progress bar")
    _engine_flag(w)
    w.set_defaults(run=cmd_sweep)

    sv = sub.add_parser("serve", help="the live server: runtime, viser UI and REST API")
    sv.add_argument("--network", default=str(default_network()), help="default: the shipped paper.json")
    sv.add_argument("--seed", type=int, default=0)
    sv.add_argument("--scenario", default="random")
    sv.add_argument("--difficulty", default="default")
    sv.add_argument("--host", default="127.0.0.1", help="both servers listen here (default: this machine only)")
    sv.add_argument("--port", type=int, default=8000, help="REST API and landing page")
    sv.add_argument("--viser-port", type=int, default=8080, help="the viser UI")
    sv.add_argument("--networks-dir", default=str(saves_dir()),
                    help="the folder saves go to (POST /api/network/save, the UI's Save); autosaves go to its "
                         "autosave/ (default: ./networks if there is one, else ~/.local/share/finegrain/networks)")
    sv.add_argument("--autosave-every", type=int, default=5, help="save the running network every N changes (0: off)")
    sv.add_argument("--fresh", action="store_true",
                    help="start on --network even when its autosave is newer (by default the server resumes from it)")
    sv.add_argument("--max-body-mb", type=float, default=5.0, help="largest request body or upload (413 above)")
    sv.add_argument("--record-minutes", type=float, default=10.0,
                    help="how much simulated time the recording keeps (the timeline, GET /api/recording)")
    sv.add_argument("--allowed-host", action="append", default=[],
                    help="another Host name the servers answer to (repeatable; loopback names always are)")
    _engine_flag(sv)
    sv.set_defaults(run=cmd_serve)

    b = sub.add_parser("bench", help="benchmarks: engine, sim, serve, ui, soak, record")
    b.add_argument("target", choices=["engine", "sim", "serve", "ui", "soak", "record"])
    b.add_argument("--seconds", type=float, default=None,
                   help="bench serve: how long to load the API (default 20); bench ui: per case (default 10); "
                        "bench soak: how long (default 120)")
    b.add_argument("--seeds", help="bench sim: episodes to run (default 0-4)")
    b.add_argument("--repeat", type=int, default=3, help="bench sim: passes over the seeds; the median is reported")
    b.add_argument("--json", action="store_true", help="print the results as JSON")
    b.add_argument("--sizes", help="comma-separated UNITS/LINKS (default 400/2000,10000/100000,100000/1000000)")
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--network", help="bench engine: time this network file (load, compile, step, settle)")
    _engine_flag(b, "bench engine and bench sim: both side by side unless one is named")
    b.add_argument("--browser", action="store_true",
                   help="bench ui: frames per second chromium renders (software WebGL, 1280x720), paused and playing")
    b.set_defaults(run=cmd_bench)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except _Problems as err:
        return _fail(err.lines)
    except UsageError as err:
        return _fail([str(err)], status=2)
    except KeyboardInterrupt:
        return 130

