"""The command line's versions, study and suite commands (``finegrain versions|study|suite ...``).

Each command opens the study database (``--db``, default: beside the networks folder), does one thing and
prints it; errors are one line and exit 2, as every command's (``UsageError``), and leave the database as it was.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Callable

ROW_EXPORT = ("row", "network", "version", "arbitration", "scenario", "difficulty", "faults", "seed", "reached_goal",
              "collisions", "time_s", "path_length_m", "min_clearance_m", "mean_speed_mps", "end", "stuck_reason",
              "longest_standstill_s", "failure_tick", "shortest_m", "error", "package_version", "settings")


class CommandError(Exception):
    """A command's one-line error (the CLI prints it and exits 2)."""


def _store(args: argparse.Namespace, read_only: bool | None = None):
    from finegrain.studies import Store, StoreError

    try:
        return Store(args.db, read_only=read_only)
    except StoreError as exc:
        raise CommandError(f"--db: {exc}") from None


def _guard(fn: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """The studies' own errors (a missing version, a bad spec, a locked database) as one line."""
    def run(args: argparse.Namespace) -> int:
        from finegrain.model import NetworkError
        from finegrain.studies import SpecError, StoreError
        from finegrain.studies.suites import SuiteError

        try:
            return fn(args)
        except (StoreError, SpecError, SuiteError, NetworkError) as exc:
            raise CommandError(str(exc).replace("\n", "; ")) from None
    return run


def write_text(path: Path, text: str) -> None:
    """All of ``text`` at ``path`` at once (a temporary file beside it renamed over it), or one clear error."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(text)
        tmp.replace(path)
    except OSError as exc:
        raise CommandError(f"cannot write {path}: {exc.strerror or exc}") from None
    finally:
        tmp.unlink(missing_ok=True)


def _print_json(data: Any) -> None:
    print(json.dumps(data, indent=2, allow_nan=False, default=str))


# --- versions --------------------------------------------------------------------------------------

def cmd_versions_list(args: argparse.Namespace) -> int:
    versions = _store(args).versions()
    if args.json:
        _print_json([v.as_dict() for v in versions])
        return 0
    import datetime

    for v in versions:
        when = datetime.datetime.fromtimestamp(v.created).strftime("%Y-%m-%d %H:%M")
        names = f" [{', '.join(v.names)}]" if v.names else ""
        parent = f" <- {v.parent[:12]}" if v.parent else ""
        print(f"{v.short}  {when}{names}{parent}  {v.message}")
    if not versions:
        print(f"no versions in {args.db}")
    return 0


def cmd_versions_show(args: argparse.Namespace) -> int:
    store = _store(args)
    v = store.version(args.version)
    net = store.network(v.id)
    info = {**v.as_dict(), "units": len(net.units), "links": len(net.links), "groups": len(net.groups),
            "behaviors": [b.id for b in net.behaviors]}
    if args.json:
        _print_json(info)
    else:
        for k, val in info.items():
            print(f"{k:10s} {val}")
    return 0


def cmd_versions_diff(args: argparse.Namespace) -> int:
    from finegrain.studies import diff

    store = _store(args)
    d = diff(store.network(args.a), store.network(args.b))
    if args.json:
        _print_json(d.as_dict())
    else:
        print("\n".join(d.lines()) or "no difference")
    return 0


def cmd_versions_export(args: argparse.Namespace) -> int:
    from finegrain.model import dump_network

    text = dump_network(_store(args).network(args.version))
    if args.out:
        write_text(Path(args.out), text)
        print(f"wrote {args.out}")
    else:
        sys.stdout.write(text)
    return 0


def cmd_versions_add(args: argparse.Namespace) -> int:
    from finegrain.model import load_network

    v = _store(args).add_version(load_network(args.file), args.message or Path(args.file).name,
                                 parent=args.parent, name=args.name)
    print(json.dumps({"id": v.id}) if args.json else f"{v.short}  {v.message}")
    return 0


def cmd_versions_name(args: argparse.Namespace) -> int:
    v = _store(args).name_version(args.version, args.name)
    print(f"{v.short}  named {args.name}")
    return 0


# --- studies ---------------------------------------------------------------------------------------

def print_study(data: dict[str, Any]) -> None:
    print(f"study {data['id']} {data['name']!r}: {data['status']}, {data['done']}/{data['total']} episodes")
    print(f"{'network':<18} {'arb.':<8} {'scenario':<10} {'diff.':<8} {'eps':>4} {'success':>8} {'95 % interval':>14} "
          f"{'coll.':>5} {'median t':>9}  ends")

    def pct(x: float | None) -> str:
        return "-" if x is None else f"{100 * x:.1f}"
    for c in data["cells"]:
        t = "-" if c["median_time_s"] is None else f"{c['median_time_s']:.1f}s"
        interval = f"{pct(c['success_low']):>6}-{pct(c['success_high']):>5}%"
        print(f"{c['network'][:18]:<18} {c['arbitration']:<8} {c['scenario'][:10]:<10} {c['difficulty']:<8} "
              f"{c['episodes']:>4} {pct(c['success_rate']):>7}% {interval} {c['collision_episodes']:>5} {t:>9}  "
              f"{c['ends']}")
    for p in data["paired"]:
        a, b = p["a"][p["differs_in"]], p["b"][p["differs_in"]]
        fixed = "/".join(str(p["a"][k]) for k in ("network", "arbitration", "scenario", "difficulty", "faults")
                         if k != p["differs_in"] and p["a"][k])
        print(f"paired {p['differs_in']} ({fixed}): {a} won {p['a_won']}, "
              f"{b} won {p['b_won']} of {p['seeds']} seeds (sign test p = {p['p_value']:.3g}); "
              f"changed outcome on seeds {p['changed_seeds'][:20]}{' ...' if len(p['changed_seeds']) > 20 else ''}")


def cmd_study_run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from finegrain.studies import load_spec, resolve, run_study
    from finegrain.studies.runner import default_workers

    spec = load_spec(args.spec)
    store = _store(args)
    base = Path(args.spec).resolve().parent if args.relative_to_spec else Path.cwd()
    study = resolve(spec, store, base)
    workers = args.workers or default_workers()
    if workers < 1:
        raise CommandError("--workers: expected at least 1")
    bar = tqdm(total=len(study.episodes), desc=f"study {study.id}", unit="ep", disable=args.quiet or args.json)

    def progress(done: int, total: int, row: dict | None) -> None:
        bar.n = done
        bar.refresh()
    try:
        record = run_study(study, store, workers=workers, backend=args.backend, progress=progress,
                           ray_address=args.ray_address)
    finally:
        bar.close()
    from finegrain.studies.report import study_json

    data = study_json(store, study.id)
    if args.plot:
        from finegrain.studies.plot import plot

        plot({"cells": data["cells"]}, Path(args.plot), f"study {study.id}: {spec.name}")
    if args.json:
        _print_json(data)
    else:
        print_study(data)
        if record["status"] == "cancelled":
            print(f"interrupted: run `finegrain study run {args.spec}` again to run the rest", file=sys.stderr)
    return 130 if record["status"] == "cancelled" else 0


def cmd_study_list(args: argparse.Namespace) -> int:
    studies = _store(args).studies()
    if args.json:
        _print_json(studies)
    for s in [] if args.json else studies:
        print(f"{s['id']}  {s['status']:<9} {s['done']:>6}/{s['total']:<6} {s['name']}")
    return 0


def cmd_study_show(args: argparse.Namespace) -> int:
    from finegrain.studies.report import study_json

    data = study_json(_store(args), args.id)
    _print_json(data) if args.json else print_study(data)
    return 0


def export_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: (json.dumps(r.get(k), sort_keys=True) if k == "settings" else r.get(k)) for k in ROW_EXPORT}
            for r in rows]


def cmd_study_export(args: argparse.Namespace) -> int:
    store = _store(args)
    rec = store.study(args.id)
    rows = export_rows(store.rows(rec["id"]))
    out = Path(args.csv or args.parquet)
    tmp = out.with_name(f".{out.name}.tmp")
    try:
        if args.csv:
            import csv

            with tmp.open("w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=ROW_EXPORT)
                w.writeheader()
                w.writerows(rows)
        else:
            try:
                import pyarrow as pa
                import pyarrow.parquet as pq
            except ImportError:
                raise CommandError("--parquet needs pyarrow: pip install pyarrow") from None
            pq.write_table(pa.Table.from_pylist(rows), tmp)
        tmp.replace(out)
    except OSError as exc:
        raise CommandError(f"cannot write {out}: {exc.strerror or exc}") from None
    finally:
        tmp.unlink(missing_ok=True)
    print(f"wrote {len(rows)} rows of study {rec['id']} to {out}")
    return 0


# --- suites ----------------------------------------------------------------------------------------

def cmd_suite_run(args: argparse.Namespace) -> int:
    from finegrain.model import load_network
    from finegrain.resources import networks_dir, shipped_network
    from finegrain.studies import suites

    store = _store(args) if Path(args.db).exists() else None
    suite = suites.load(store, args.suite)
    if args.network:
        network_path = Path(args.network)
    elif (networks_dir() / f"{suite.network}.json").is_file():
        network_path = shipped_network(suite.network)
    else:
        network_path = Path(suite.network)
    results = suites.check(suite, load_network(network_path), workers=args.workers)
    worse = [r for r in results if r["verdict"] == "worse"]
    if args.json:
        _print_json({"suite": suite.name, "network": str(network_path), "episodes": len(results),
                     "worse": len(worse), "results": results})
    else:
        for r in results:
            if r["verdict"] != "same":
                print(f"{r['verdict']}: {r['label']}: {'; '.join(r['why'])}")
        counts = {v: sum(r["verdict"] == v for r in results) for v in ("same", "better", "worse")}
        print(f"suite {suite.name} on {network_path}: {len(results)} episodes, {counts['same']} same, "
              f"{counts['better']} better, {counts['worse']} worse")
    return 1 if worse else 0


def cmd_suite_pin(args: argparse.Namespace) -> int:
    from finegrain.model import load_network
    from finegrain.studies import parse_seeds, suites

    try:
        seeds = parse_seeds(args.seeds)
    except ValueError as exc:
        raise CommandError(f"--seeds: {exc}") from None
    settings = json.loads(args.settings) if args.settings else {}
    suite = suites.pin(args.name, load_network(args.network), args.network_name or Path(args.network).stem,
                       seeds=seeds, scenarios=args.scenarios.split(","), difficulties=args.difficulties.split(","),
                       arbitrations=args.arbitrations.split(","), settings=settings, workers=args.workers)
    if args.out:
        write_text(Path(args.out), suites.suite_text(suite))
        print(f"wrote suite {suite.name} ({len(suite.episodes)} episodes) to {args.out}")
    else:
        suites.save(_store(args), suite)
        print(f"pinned suite {suite.name}: {len(suite.episodes)} episodes in {args.db}")
    return 0


def cmd_suite_list(args: argparse.Namespace) -> int:
    from finegrain.studies.suites import shipped_suites_dir

    store = _store(args) if Path(args.db).exists() else None
    for name in store.suite_names() if store else []:
        print(f"{name}  (in {args.db})")
    for path in sorted(shipped_suites_dir().glob("*.json")):
        print(f"{path.stem}  (shipped)")
    return 0


# --- compare --------------------------------------------------------------------------------------

def network_of(ref: str, args: argparse.Namespace):
    """A network file, or a version of the database (id, first digits or name)."""
    from finegrain.model import load_network

    if ref.endswith(".json") or Path(ref).is_file():
        return load_network(ref)
    return _store(args).network(ref)


def cmd_compare(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from finegrain.sim.episode import EpisodeSettings
    from finegrain.studies.compare import compare, level_off

    a, b = network_of(args.a, args), network_of(args.b, args)
    if args.level_off is not None:
        try:
            b = level_off(b, args.level_off)
        except ValueError as exc:
            raise CommandError(f"--level-off: {exc}") from None
    settings = replace(EpisodeSettings(), scenario=args.scenario, difficulty=args.difficulty,
                       arbitration=args.arbitration, max_time=args.max_time)
    r = compare(a, b, args.seed, settings, arbitration_b=args.b_arbitration)
    if args.json:
        _print_json(r)
        return 0
    first, pose = r["first_command_difference"], r["first_pose_difference"]
    if first is None:
        print(f"seed {args.seed}: A and B never part (their commands are the same on every tick)")
    else:
        poses = "never differ" if pose is None else f"from tick {pose['tick']}"
        print(f"seed {args.seed}: the commands first differ at tick {first['tick']} ({first['time_s']:.2f} s); "
              f"the poses {poses}")
        da, db = r["decision_a"], r["decision_b"]
        wa, wb = da["winner"], db["winner"]
        if r["flipped_by"]:
            share = "" if r["flipped_share"] is None else f" ({100 * r['flipped_share']:.0f} % of the change)"
            print(f"  A chose {wa['heading_deg']:+.0f} deg (margin {da['margin']:.3f}), B {wb['heading_deg']:+.0f} deg "
                  f"(margin {db['margin']:.3f}): flipped by {r['flipped_by']}{share}")
        else:
            print("  the same heading won in both: the commands differ in speed")
    print(f"  silent differences (no signal before they parted): {len(r['silent'])}; "
          f"carrying one: {len(r['carried_signal'])}")
    for side in ("a", "b"):
        m = r[side]
        print(f"  {side.upper()}: {m['end']}, {m['time_s']:.1f} s, {m['collisions']} collisions, path "
              f"{m['path_length_m']:.1f} m")
    return 0


# --- tuning ---------------------------------------------------------------------------------------

def cmd_tune(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from finegrain.studies.runner import default_workers
    from finegrain.studies.tune import load_tune_spec, run_tune

    spec = load_tune_spec(args.spec)
    store = _store(args)
    bar = tqdm(total=spec.search.trials, desc="trials", unit="trial", disable=args.quiet or args.json)

    def progress(p: dict[str, Any]) -> None:
        bar.n = p["trial"] + 1
        bar.set_postfix(objective=f"{p['objective']:.3f}", best=f"{p['best']:.3f}")
    try:
        result = run_tune(spec, store, Path.cwd(), workers=args.workers or default_workers(), backend=args.backend,
                          progress=progress)
    finally:
        bar.close()
    if args.json:
        _print_json(result)
    elif result["status"] != "done":
        print(f"tuning {result['id']}: {result['status']} after {result['trials']} trials; run it again to go on")
    else:
        base, best = result["baseline"]["objective"], result["best"]
        top = max(h["objective"] for h in result["history"])
        print(f"tuning {result['id']}: {result['trials']} trials; training objective {base:.3f} as the network was, "
              f"{top:.3f} at best; the winner on the validation seeds: trial {best['trial']} "
              f"({best['objective']:.3f} in training)")
        for name, value in best["params"].items():
            print(f"  {name.split(':', 1)[1]} = {value:+.4f}")
        v = result["validation"]
        if result["unchanged"]:
            print(f"validation objective {v['objective']:.3f}: the network as it was won on the validation "
                  f"seeds; no new version")
            return 0
        print(f"validation objective {v['objective']:.3f} on seeds the search never saw; new version "
              f"{result['version'][:12]} (parent {result['parent'][:12]}); study {v['study']}:")
        for p in v["paired"]:
            print(f"  {p['a']['difficulty']}: the parent won {p['a_won']}, the tuned network {p['b_won']} of "
                  f"{p['seeds']} seeds (sign test p = {p['p_value']:.3g})")
    return 0 if result["status"] == "done" else 130


# --- the parsers -----------------------------------------------------------------------------------

def db_flag(p: argparse.ArgumentParser) -> None:
    from finegrain.resources import saves_dir

    p.add_argument("--db", default=str(saves_dir().parent / "finegrain.db"),
                   help="the study database (default: finegrain.db beside the networks folder)")


def add_versions(command: Callable[..., Any], subcommands: Callable[..., Any], sub: Any) -> None:
    v = command(sub, "versions", "stored versions of networks: list, show, diff, export, add, name")
    acts = subcommands(v, "action", "what to do")
    for name, help_, fn in (("list", "every version, newest first", cmd_versions_list),
                            ("show", "one version: its id, parent, message, names and size", cmd_versions_show),
                            ("diff", "what changed from version A to version B", cmd_versions_diff),
                            ("export", "a version as a network file", cmd_versions_export),
                            ("add", "store a network file as a version", cmd_versions_add),
                            ("name", "give a version a name", cmd_versions_name)):
        p = command(acts, name, help_)
        db_flag(p)
        p.set_defaults(run=_guard(fn))
        if name in ("show", "export", "name"):
            p.add_argument("version", help="a version id (or its first digits) or a name")
        if name == "diff":
            p.add_argument("a", help="the version before (id, first digits or name)")
            p.add_argument("b", help="the version after")
        if name == "export":
            p.add_argument("--out", help="write it here (default: print it)")
        if name == "add":
            p.add_argument("file", help="the network file")
            p.add_argument("--message", help="what this version is (default: the file's name)")
            p.add_argument("--name", help="name it, as version ids are hard to remember")
            p.add_argument("--parent", help="the version it was made from")
        if name == "name":
            p.add_argument("name", help="the name")
        if name in ("list", "show", "diff", "add"):
            p.add_argument("--json", action="store_true", help="print JSON")


def add_study(command: Callable[..., Any], subcommands: Callable[..., Any], sub: Any) -> None:
    s = command(sub, "study", "many seeded episodes of network versions, stored with intervals and replayable rows")
    acts = subcommands(s, "action", "what to do")
    run = command(acts, "run", "run (or resume) the study of a spec file (.toml or .json)")
    run.add_argument("spec", help="the study spec: name, networks, arbitrations, scenarios, difficulties, seeds, "
                                  "faults, settings")
    run.add_argument("--workers", type=int, default=None, help="episodes at once (default: every core)")
    run.add_argument("--backend", choices=["process", "ray"], default="process",
                     help="processes of this machine, or Ray (pip install 'finegrain[cluster]')")
    run.add_argument("--ray-address", default=None, help="join this Ray cluster (default: a local Ray)")
    run.add_argument("--plot", metavar="FILE.png", help="write the study's plot here")
    run.add_argument("--relative-to-spec", action="store_true",
                     help="read the spec's network paths from the spec's folder (default: the current folder)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--json", action="store_true", help="print the study as JSON (id, status, cells, paired)")
    lst = command(acts, "list", "every study, newest first")
    lst.add_argument("--json", action="store_true", help="print JSON")
    show = command(acts, "show", "a study's cells with intervals and its paired comparisons")
    show.add_argument("id", help="the study's id (or its first digits)")
    show.add_argument("--json", action="store_true", help="print JSON")
    exp = command(acts, "export", "a study's rows as a CSV or Parquet file")
    exp.add_argument("id", help="the study's id (or its first digits)")
    fmt = exp.add_mutually_exclusive_group(required=True)
    fmt.add_argument("--csv", metavar="FILE", help="write a CSV")
    fmt.add_argument("--parquet", metavar="FILE", help="write a Parquet file")
    for p, fn in ((run, cmd_study_run), (lst, cmd_study_list), (show, cmd_study_show), (exp, cmd_study_export)):
        db_flag(p)
        p.set_defaults(run=_guard(fn))


def add_suite(command: Callable[..., Any], subcommands: Callable[..., Any], sub: Any) -> None:
    s = command(sub, "suite", "golden episodes: pin outcomes, then check a network against them")
    acts = subcommands(s, "action", "what to do")
    run = command(acts, "run", "run a suite on a network; exit 1 when an outcome got worse (each named)")
    run.add_argument("suite", help="the suite's name (the database's, or a shipped one: paper, paper_level1, ...)")
    run.add_argument("--network", help="the network file (default: the network the suite was pinned on)")
    run.add_argument("--workers", type=int, default=2, help="episodes at once (default 2)")
    run.add_argument("--json", action="store_true", help="print every episode's verdict as JSON")
    pin = command(acts, "pin", "run episodes on a network and pin their outcomes as a suite")
    pin.add_argument("name", help="the suite's name")
    pin.add_argument("--network", required=True, help="the network file whose outcomes are pinned")
    pin.add_argument("--network-name", help="the name the suite gives it (default: the file's stem)")
    pin.add_argument("--seeds", default="0-19", help="for example 0-19 (default)")
    pin.add_argument("--scenarios", default="random", help="comma-separated (default random)")
    pin.add_argument("--difficulties", default="easy,default,hard", help="comma-separated (default all three)")
    pin.add_argument("--arbitrations", default="fusion", help="comma-separated (default fusion)")
    pin.add_argument("--settings", help="EpisodeSettings fields as a JSON object, for example '{\"max_time\": 120}'")
    pin.add_argument("--workers", type=int, default=2, help="episodes at once (default 2)")
    pin.add_argument("--out", help="write the suite to this file instead of the database")
    lst = command(acts, "list", "the suites of the database and the shipped ones")
    for p, fn in ((run, cmd_suite_run), (pin, cmd_suite_pin), (lst, cmd_suite_list)):
        db_flag(p)
        p.set_defaults(run=_guard(fn))


def add_tune(command: Callable[..., Any], subcommands: Callable[..., Any], sub: Any) -> None:
    t = command(sub, "tune", "search link weights and unit parameters with optuna; validate; store the winner")
    t.add_argument("spec", help="the tuning spec (.toml or .json): network, parameters, objective, search")
    t.add_argument("--workers", type=int, default=None, help="episodes at once (default: every core)")
    t.add_argument("--backend", choices=["process", "ray"], default="process",
                   help="processes of this machine, or Ray (pip install 'finegrain[cluster]')")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.add_argument("--json", action="store_true", help="print the result as JSON (id, trials, best, validation, "
                                                       "version)")
    db_flag(t)
    t.set_defaults(run=_guard(cmd_tune))


def add_compare(command: Callable[..., Any], subcommands: Callable[..., Any], sub: Any) -> None:
    c = command(sub, "compare", "two networks on one seed in lock-step: where they first part, and which behavior "
                                "flipped the decision")
    c.add_argument("a", help="network A: a file, or a version (id, first digits or name)")
    c.add_argument("b", help="network B, the same way")
    c.add_argument("--seed", type=int, required=True, help="the episode's seed")
    c.add_argument("--scenario", default="random", help="a named scenario (default random)")
    c.add_argument("--difficulty", default="default", help="easy, default or hard")
    c.add_argument("--arbitration", choices=["fusion", "priority"], default="fusion",
                   help="A's arbitration (and B's, unless --b-arbitration)")
    c.add_argument("--b-arbitration", choices=["fusion", "priority"], default=None,
                   help="B's arbitration: compare one network under both with `compare N N --b-arbitration priority`")
    c.add_argument("--level-off", type=int, default=None, metavar="LEVEL",
                   help="B with every behavior of this level of competence disabled")
    c.add_argument("--max-time", type=float, default=300.0, help="seconds of simulated time (default 300)")
    c.add_argument("--json", action="store_true", help="print the comparison as JSON")
    db_flag(c)
    c.set_defaults(run=_guard(cmd_compare))
