"""The command line: ``python -m app`` (or ``finegrain``) COMMAND ...

Every error a user can cause (a bad file, a bad flag, a bad frame) ends with
one message per problem on standard error, nothing on standard output, and a
non-zero exit status; never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Sequence

from app.model import Frames, NetworkError, dump_json_schema, load_network, parse_json, validate_model

SCHEMA_PATH = Path(__file__).resolve().parent.parent / "static" / "network.schema.json"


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
    from app.engine import CompileError, compile_network

    try:
        return compile_network(net, arbitration=arbitration)
    except CompileError as exc:
        raise _Problems([f"{path}: {exc}"]) from None


# --- commands ----------------------------------------------------------------------------


def cmd_validate(args: argparse.Namespace) -> int:
    from app.engine import compile_network

    net = _load(args.file)
    c = compile_network(net)
    n_in = int(c.is_input.sum())
    print(
        f"{args.file}: valid network {net.name or '(unnamed)'!r}: {len(net.units)} units "
        f"({n_in} input, {len(net.units) - n_in} compute), {len(net.links)} links "
        f"({int(c.back_link.sum())} back), {len(net.groups)} groups, {len(net.behaviors)} behaviors, "
        f"tags {list(c.tag_names)}"
    )
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    from app.engine.evaluate import evaluate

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
    from app.build.shipped import NETWORKS_DIR, stale_files, write_files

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


def cmd_bench(args: argparse.Namespace) -> int:
    if args.target == "engine":
        from app.bench import engine as bench

        sizes = bench.SIZES if args.sizes is None else tuple(_parse_size(s) for s in args.sizes.split(","))
        if args.json:
            result = bench.run(sizes=sizes, seed=args.seed)
            print(json.dumps(result, indent=2))
        else:
            print("engine step vs. CSR weighted sum on the same links (medians)")
            bench.run(sizes=sizes, seed=args.seed, progress=lambda row: print(bench.format_row(row), flush=True))
        return 0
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
    def error(self, message: str) -> None:  # one line and exit 2, as argparse does, without usage noise
        self.exit(2, f"error: {self.prog}: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="python -m app", description="Fine-grained behavior networks for mobile robots.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    v = sub.add_parser("validate", help="check a network file against format v1")
    v.add_argument("file")
    v.set_defaults(run=cmd_validate)

    e = sub.add_parser("eval", help="run frames of inputs through a network offline; print every step as JSON")
    e.add_argument("network")
    e.add_argument("--frames", required=True, help="JSON file {\"frames\": [{\"inputs\": {...}, \"steps\": N}]}")
    e.add_argument("--arbitration", choices=["fusion", "priority"], default="fusion",
                   help="fusion (as the network is written) or priority (the subsumption baseline)")
    e.set_defaults(run=cmd_eval)

    s = sub.add_parser("schema", help="print the JSON Schema of format v1 (or --write / --check the static copy)")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--write", action="store_true", help=f"write it to {SCHEMA_PATH.relative_to(SCHEMA_PATH.parent.parent)}")
    g.add_argument("--check", action="store_true", help="fail if the static copy differs from the models")
    s.set_defaults(run=cmd_schema)

    n = sub.add_parser("networks", help="regenerate the shipped networks in networks/ from code (or --check them)")
    n.add_argument("action", choices=["build"])
    n.add_argument("--check", action="store_true", help="fail if a shipped file differs from what the code generates")
    n.set_defaults(run=cmd_networks)

    b = sub.add_parser("bench", help="benchmarks: engine")
    b.add_argument("target", choices=["engine"])
    b.add_argument("--json", action="store_true", help="print the results as JSON")
    b.add_argument("--sizes", help="comma-separated UNITS/LINKS (default 400/2000,10000/100000,100000/1000000)")
    b.add_argument("--seed", type=int, default=0)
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

