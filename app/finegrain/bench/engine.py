"""``finegrain bench engine``: one engine step against a plain CSR weighted sum.

For each size a seeded random network is built (``finegrain.build.random_network``)
and stepped under two tag loads:

- ``realistic``: as in the vehicle loop, each control tick sets new input on
  a few input groups (one every tick, like MOVEMENT; two more every tenth
  tick, like a VMT's LENGTH and OBSTACLE), then runs ``steps_per_tick`` steps;
- ``worst``: every input unit is set before every step, so tags are on every
  unit they can reach, every step.

Beside it, on the same links and timed right after each step (so that both
see the same load on a shared machine), the median time of ``csr @ outputs``
with scipy.sparse (when scipy is installed): the weighted sum that a step
must do at least, with none of the functions, gating or tags. ``ratio`` is
step / that. Also reported: the CSR product repeated back to back
(``csr_hot_s``, ``ratio_hot``), whose 12 MB of data then stay in cache, which
a step's larger working set cannot. Every row is timed for each engine
backend (``numpy``, ``compiled``), one after the other in one process.

``--network FILE`` times that file instead (``run_file``): how long it takes
to load (parse and validate) and to compile, then, per backend, one step and
one ``settle`` after fresh random values on every input unit (as a control
tick after a VMT), beside the CSR product of its links.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from typing import Any

import numpy as np

from finegrain.bench import json_flag
from finegrain.build import random_network
from finegrain.build.random_network import random_network_data
from finegrain.cli import UsageError, engine_flag, load_network_file, use_engine
from finegrain.engine import Engine, compile_network
from finegrain.model import Network, parse_network

SIZES = ((400, 2_000), (10_000, 100_000), (100_000, 1_000_000))
# Issue 24's targets, through the public API: the paper network's Engine.step() after fresh inputs, a
# 100,000-unit, 860,000-link network's parse_network (of its text) + compile, and its step over the CSR product.
PAPER_STEP_TARGET_US, BIG_LOAD_TARGET_S, BIG_RATIO_TARGET, BIG = 6.0, 1.0, 1.5, (100_000, 860_000)
# Issue 13's targets for a 100,000-unit network (about a million links): load (parse and validate) and compile.
LOAD_TARGET_S, COMPILE_TARGET_S, TARGET_UNITS = 1.5, 0.3, 100_000


def time_load(raw: str | bytes, repeats: int = 3) -> tuple[Network, dict[str, float]]:
    """The network in ``raw``, and the medians over ``repeats`` of loading it (``parse_network``: read and
    validate) and compiling it, in wall time and in this process's CPU time (less moved by a busy machine)."""
    load, compile_, load_cpu, compile_cpu = [], [], [], []
    for _ in range(repeats):
        net = None  # the previous one freed first, as a fresh process would have it
        w0, c0 = time.perf_counter(), time.process_time()
        net = parse_network(raw)
        w1, c1 = time.perf_counter(), time.process_time()
        compile_network(net)
        w2, c2 = time.perf_counter(), time.process_time()
        load.append(w1 - w0)
        compile_.append(w2 - w1)
        load_cpu.append(c1 - c0)
        compile_cpu.append(c2 - c1)
    assert net is not None
    return net, {"load_s": statistics.median(load), "compile_s": statistics.median(compile_),
                 "load_cpu_s": statistics.median(load_cpu), "compile_cpu_s": statistics.median(compile_cpu),
                 "load_repeats": repeats}


def format_load(row: dict[str, Any]) -> str:
    """``load 1.21 s (cpu 1.02), compile 0.25 s (cpu 0.22)``, with the targets at 100,000 units and more."""
    text = (f"load {row['load_s']:.2f} s (cpu {row['load_cpu_s']:.2f}), compile {row['compile_s']:.3f} s "
            f"(cpu {row['compile_cpu_s']:.3f}), medians of {row['load_repeats']}")
    if row["units"] >= TARGET_UNITS:
        text += f"; targets at {TARGET_UNITS:,} units: load <= {LOAD_TARGET_S} s, compile <= {COMPILE_TARGET_S} s"
    return text


def _csr_matvec(compiled):
    """``csr @ outputs`` on the network's links with scipy.sparse, or None without scipy."""
    try:
        import scipy.sparse as sp
    except ImportError:
        return None
    n = compiled.n_units
    m = sp.csr_matrix((compiled.link_weight, (compiled.link_target, compiled.link_source)), shape=(n, n))
    return lambda outputs: m @ outputs


def _time_csr(csr, engine: Engine, times: list[int]) -> None:
    """The CSR product on the engine's outputs, timed right after a step (both see the same machine)."""
    if csr is not None:
        outputs = engine.outputs
        t0 = time.perf_counter_ns()
        csr(outputs)
        times.append(time.perf_counter_ns() - t0)


def _measure(engine: Engine, groups: list[np.ndarray], load: str, steps: int, rng: np.random.Generator,
             steps_per_tick: int) -> tuple[float, float | None, float]:
    """Median seconds of one step and of the CSR product timed right after it (so both see
    the same machine), and the mean share of units emitting a tag after a step."""
    csr = _csr_matvec(engine.compiled)
    csr_times: list[int] = []  # filled by _time_csr
    step_times, emitting = [], []
    all_inputs = np.concatenate(groups)
    for k in range(steps):
        if load == "worst":
            engine.set_input_array(all_inputs, rng.uniform(-1, 1, all_inputs.size))
        elif k % steps_per_tick == 0:
            tick = k // steps_per_tick
            chosen = [groups[tick % len(groups)]]
            if tick % 10 == 0:
                chosen += [groups[(tick + 1 + j) % len(groups)] for j in range(2)]
            idx = np.concatenate(chosen)
            engine.set_input_array(idx, rng.uniform(-1, 1, idx.size))
        t0 = time.perf_counter_ns()
        engine.step()
        step_times.append(time.perf_counter_ns() - t0)
        _time_csr(csr, engine, csr_times)
        emitting.append(engine.emitting.size)
    csr_s = statistics.median(csr_times) * 1e-9 if csr_times else None
    return statistics.median(step_times) * 1e-9, csr_s, float(np.mean(emitting)) / engine.compiled.n_units


def _hot_csr(engine: Engine, repeats: int) -> float | None:
    """Median of the CSR product repeated back to back: its data stays in cache."""
    csr = _csr_matvec(engine.compiled)
    if csr is None:
        return None
    outputs, times = engine.outputs, []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        csr(outputs)
        times.append(time.perf_counter_ns() - t0)
    return statistics.median(times) * 1e-9


BACKENDS = ("numpy", "compiled")


def _engines(compiled, backends) -> list[tuple[Engine, float]]:
    """One engine per backend, each with the time of a first step on a throwaway engine (for the
    compiled one: loading its kernels from numba's cache, or compiling them on a cold cache)."""
    out = []
    for b in backends:
        t0 = time.perf_counter_ns()
        Engine(compiled, backend=b).step()
        out.append((Engine(compiled, backend=b), (time.perf_counter_ns() - t0) * 1e-9))
    return out


def run(sizes=SIZES, seed: int = 0, steps_per_tick: int = 7, progress=None, backends=BACKENDS) -> dict[str, Any]:
    rows, loads = [], []
    for n_units, n_links in sizes:
        # Loaded from its file's text, as a user's network would be, and timed.
        net, times = time_load(json.dumps(random_network_data(n_units, n_links, seed=seed)).encode())
        load_row = {"units": len(net.units), "links": len(net.links), **times}
        loads.append(load_row)
        if progress:
            progress(load_row)
        compiled = compile_network(net)
        groups = [np.array([compiled.index[u.id] for u in net.group_units(g.id)]) for g in net.groups
                  if net.group_units(g.id)[0].is_input]
        steps = 3000 if n_units <= 1000 else 500 if n_units <= 20_000 else 200
        for engine, _ in _engines(compiled, backends):
            rng = np.random.default_rng(seed)
            for load in ("realistic", "worst"):
                step_s, csr_s, share = _measure(engine, groups, load, steps, rng, steps_per_tick)
                hot = _hot_csr(engine, steps)
                row = {"units": compiled.n_units, "links": len(net.links), "backend": engine.backend,
                       "tag_load": load, "step_s": step_s, "csr_s": csr_s, "ratio": step_s / csr_s if csr_s else None,
                       "emitting_share": round(share, 4), "csr_hot_s": hot, "ratio_hot": step_s / hot if hot else None}
                rows.append(row)
                if progress:
                    progress(row)
    return {"sizes": rows, "loads": loads}


def one_engine(backends=BACKENDS, seed: int = 7) -> list[dict[str, Any]]:
    """Issue 24's figures per backend: the paper network's ``Engine.step()`` after new values on every input (public
    API, median of 5,000), and on a ``BIG`` random network (not one of ``SIZES``) ``parse_network`` of its text +
    compile (median of 3) and one step over the CSR product of its links (median of 20, worst tag load)."""
    from finegrain.model import load_network
    from finegrain.resources import default_network

    paper = compile_network(load_network(default_network()))
    text = json.dumps(random_network_data(*BIG, seed=seed))
    big, times = time_load(text)
    big_c = compile_network(big)
    rows = [{"what": "load", "load_compile_s": times["load_s"] + times["compile_s"], **times}]
    for engine, _ in _engines(paper, backends):
        rng = np.random.default_rng(seed)
        inputs = np.flatnonzero(paper.is_input)
        step = []
        for _ in range(5000):
            engine.set_input_array(inputs, rng.uniform(-1, 1, inputs.size))
            t0 = time.perf_counter_ns()
            engine.step()
            step.append(time.perf_counter_ns() - t0)
        rows.append({"what": "paper", "backend": engine.backend, "step_us": _median_ns(step) * 1e6})
    groups = [np.flatnonzero(big_c.is_input)]
    for engine, _ in _engines(big_c, backends):
        step_s, csr_s, _ = _measure(engine, groups, "worst", 20, np.random.default_rng(seed), 1)
        rows.append({"what": "big", "backend": engine.backend, "step_s": step_s, "csr_s": csr_s,
                     "ratio": step_s / csr_s if csr_s else None})
    return rows


def format_one_engine(row: dict[str, Any]) -> str:
    def verdict(ok: bool) -> str:
        return "met" if ok else "not met"
    if row["what"] == "load":
        return (f"issue 24: {BIG[0]:,} units / {BIG[1]:,} links: parse_network(text) + compile "
                f"{row['load_compile_s']:.2f} s (parse {row['load_s']:.2f}, compile {row['compile_s']:.2f}); "
                f"target <= {BIG_LOAD_TARGET_S} s: {verdict(row['load_compile_s'] <= BIG_LOAD_TARGET_S)}")
    if row["what"] == "paper":
        return (f"issue 24: paper network, Engine.step() after fresh inputs, {row['backend']:<8} "
                f"{row['step_us']:6.2f} us; target <= {PAPER_STEP_TARGET_US} us (compiled): "
                f"{verdict(row['step_us'] <= PAPER_STEP_TARGET_US) if row['backend'] == 'compiled' else '-'}")
    ratio = f"{row['ratio']:.2f}x" if row["ratio"] else "(no scipy)"
    met = verdict(bool(row["ratio"]) and row["ratio"] <= BIG_RATIO_TARGET) if row["backend"] == "compiled" else "-"
    return (f"issue 24: that network, one step / CSR, {row['backend']:<8} {row['step_s'] * 1e3:7.2f} ms / "
            f"{(row['csr_s'] or 0) * 1e3:.2f} ms = {ratio}; target <= {BIG_RATIO_TARGET}x (compiled): {met}")


def _median_ns(times: list[int]) -> float:
    return statistics.median(times) * 1e-9


def run_file(path: str, seed: int = 0, ticks: int | None = None, backends=BACKENDS, progress=None) -> dict[str, Any]:
    """Load and compile the network file (timed), then per backend: one step and one settle after fresh
    random values on every input unit, each beside the CSR product of its links timed right after it."""
    with open(path, "rb") as f:
        raw = f.read()
    # numba's import and the load of its cached kernels, paid once per process: not part of the file's times.
    t0 = time.perf_counter_ns()
    compile_network(random_network(20, 40, seed=seed))
    kernel_import_s = (time.perf_counter_ns() - t0) * 1e-9
    net, times = time_load(raw)
    compiled = compile_network(net)
    head = {"network": path, "units": compiled.n_units, "links": len(net.links), **times,
            "kernel_import_s": kernel_import_s}
    if progress:
        progress(head)
    csr = _csr_matvec(compiled)
    inputs = np.flatnonzero(compiled.is_input)
    ticks = ticks or (3000 if compiled.n_units <= 1000 else 300 if compiled.n_units <= 20_000 else 20)
    rows = []
    for engine, first_step_s in _engines(compiled, backends):
        rng = np.random.default_rng(seed)
        csr_times: list[int] = []  # filled by _time_csr
        step, settle, settle_steps = [], [], []
        for _ in range(ticks):
            engine.set_input_array(inputs, rng.uniform(-1, 1, inputs.size))
            t0 = time.perf_counter_ns()
            engine.step()
            step.append(time.perf_counter_ns() - t0)
            engine.set_input_array(inputs, rng.uniform(-1, 1, inputs.size))
            t0 = time.perf_counter_ns()
            settle_steps.append(engine.settle())
            settle.append(time.perf_counter_ns() - t0)
            _time_csr(csr, engine, csr_times)
        csr_s = _median_ns(csr_times) if csr_times else None
        row = {"backend": engine.backend, "step_s": _median_ns(step), "settle_s": _median_ns(settle),
               "settle_steps": statistics.median(settle_steps), "csr_s": csr_s,
               "ratio": _median_ns(step) / csr_s if csr_s else None, "ticks": ticks, "first_step_s": first_step_s}
        rows.append(row)
        if progress:
            progress(row)
    return {**head, "backends": rows}


def format_file_row(row: dict[str, Any]) -> str:
    if "backend" not in row:
        return (f"{row['network']}: {row['units']:,} units, {row['links']:,} links; {format_load(row)} "
                f"(numba's import and cache before: {row['kernel_import_s']:.2f} s)")
    csr = f"csr {row['csr_s'] * 1e6:8.1f} us  ratio {row['ratio']:5.2f}x" if row["csr_s"] else "csr: (no scipy)"
    return (f"  {row['backend']:<8}  step {row['step_s'] * 1e6:9.1f} us  settle {row['settle_s'] * 1e6:9.1f} us "
            f"({row['settle_steps']:g} steps)  {csr}  (medians of {row['ticks']} ticks; first step "
            f"{row['first_step_s']:.3f} s)")


def format_row(row: dict[str, Any]) -> str:
    if "load_s" in row:
        return f"{row['units']:>7} units {row['links']:>8} links  {format_load(row)}"
    if not row["csr_s"]:
        csr = "csr: (no scipy)"
    else:
        csr = (f"csr {row['csr_s'] * 1e6:8.1f} us  ratio {row['ratio']:5.2f}x"
               f"  (csr in a hot loop {row['csr_hot_s'] * 1e6:8.1f} us, ratio {row['ratio_hot']:5.2f}x)")
    return (f"{row['units']:>7} units {row['links']:>8} links  {row['backend']:<8}  {row['tag_load']:<9}  "
            f"step {row['step_s'] * 1e6:8.1f} us"
            f"  {csr}  tags on {row['emitting_share'] * 100:5.1f}% of units")


# --- finegrain bench engine ------------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--sizes", metavar="UNITS/LINKS,...",
                       help="the random networks, comma-separated (default 400/2000,10000/100000,100000/1000000)")
    which.add_argument("--network", metavar="FILE", help="time this network file instead: load, compile, step, settle")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random networks and inputs (default 0)")
    engine_flag(parser, "auto here times both, side by side")
    json_flag(parser)


def main(args: argparse.Namespace) -> int:
    backends = BACKENDS if args.engine == "auto" else (use_engine(args),)
    if args.network:
        load_network_file(args.network)  # a clear error for a bad file, before any timing
        show = None if args.json else (lambda row: print(format_file_row(row), flush=True))
        if show:
            print("engine step and settle after fresh random inputs vs. CSR weighted sum (medians)")
        result = run_file(args.network, seed=args.seed, backends=backends, progress=show)
    else:
        sizes = SIZES if args.sizes is None else tuple(_parse_size(s) for s in args.sizes.split(","))
        targets = one_engine(backends) if args.sizes is None else []
        if not args.json:
            print(f"load average {os.getloadavg()[0]:.2f}")
            for row in targets:
                print(format_one_engine(row), flush=True)
            print("engine step vs. CSR weighted sum on the same links (medians)")
        result = run(sizes=sizes, seed=args.seed, backends=backends,
                     progress=None if args.json else (lambda row: print(format_row(row), flush=True)))
        result["one_engine"] = targets
    if args.json:
        print(json.dumps(result, indent=2))
    return 0


def _parse_size(text: str) -> tuple[int, int]:
    try:
        units, links = text.split("/")
        size = int(units), int(links)
    except ValueError:
        raise UsageError(f"--sizes: {text!r} is not UNITS/LINKS (for example 400/2000)") from None
    if size[0] < 2 or size[1] < 1:
        raise UsageError(f"--sizes: {text!r} needs at least 2 units and 1 link")
    return size
