"""Reading and writing network files: strict JSON in, canonical JSON out."""

from __future__ import annotations

import gc
import json
import re
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable

from pydantic import BaseModel, ValidationError

from .fastload import fast_parse_network
from .rules import NetworkRuleViolation, Problem
from .schema import OUTPUT_FUNCTIONS, VERSION, Fragment, Network


class NetworkError(ValueError):
    """A file, body or object that is not a valid network; ``problems`` name each fault."""

    def __init__(self, problems: list[Problem], source: str | None = None):
        self.problems = problems
        self.source = source
        head = f"{source}: " if source else ""
        super().__init__(head + "; ".join(map(str, problems)))

    def lines(self) -> list[str]:
        return [str(p) for p in self.problems]


def error_path(loc: tuple[Any, ...]) -> str:
    """A pydantic error location as a file path: ``('units', 3, 'output', 'gain')`` -> ``units[3].output.gain``."""
    out = ""
    for k, part in enumerate(loc):
        # The discriminated union of output functions adds the fn name to the path: drop it.
        if isinstance(part, str) and part in OUTPUT_FUNCTIONS and k and loc[k - 1] == "output":
            continue
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def problems_from_validation_error(err: ValidationError) -> list[Problem]:
    """Turn pydantic's errors into problems with file paths and the offending value."""
    return problems_from_errors(err.errors(), lambda loc: error_path(loc))


def problems_from_errors(errors: Any, path_of: Callable[[tuple[Any, ...]], str]) -> list[Problem]:
    """pydantic's error dicts as problems; ``path_of`` turns a location into a path. A network's rule
    violations keep their own paths, below the path of the network they are about."""
    problems: list[Problem] = []
    for e in errors:
        loc = tuple(e["loc"])
        cause = (e.get("ctx") or {}).get("error")
        if isinstance(cause, NetworkRuleViolation):
            where = path_of(loc) if loc else ""
            where = "" if where in ("", "body") else where + "."
            problems.extend(Problem(where + p.path, p.message) for p in cause.problems)
            continue
        kind = e["type"]
        if kind == "extra_forbidden":
            msg = "unknown field"
        elif kind == "missing":
            msg = "required field is missing"
        else:
            msg = f"{e['msg']} (got {_short(e.get('input'))})"
        problems.append(Problem(path_of(loc), msg))
    return problems


class _StrictJsonError(ValueError):
    """Raised by the hooks of ``parse_json``; the scanner then finds where it is."""


def _reject_constant(name: str) -> Any:
    raise _StrictJsonError(f"{name} is not a number in JSON")


def _no_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    obj: dict[str, Any] = {}
    for key, value in pairs:
        if key in obj:
            raise _StrictJsonError(f"key {key!r} appears twice in one object")
        obj[key] = value
    return obj


_SPACE = re.compile(r"[ \t\n\r]*")
_LITERAL = re.compile(r"-?[0-9A-Za-z_.+\-]+")
_CONSTANTS = ("NaN", "Infinity", "-Infinity")


def _line_column(text: str, pos: int) -> str:
    line, line_start = text.count("\n", 0, pos) + 1, text.rfind("\n", 0, pos)
    return f"line {line} column {pos - line_start}"


def _locate(text: str, stop: int | None = None, container: bool = False) -> tuple[int, str, str | None]:
    """Walk the JSON text keeping the path to the current value, and return ``(position, path, fault)``
    of the first NaN/Infinity or repeated key (``fault`` says which), or of ``stop`` (``fault`` None).

    Used only once ``json`` has refused the text, so it is lenient: it stops at anything it cannot read.
    ``container``: the path of the array or object that holds ``stop``, not of the value there.
    A frame of the path is ``[index]`` in an array, or ``[key, keys seen, expecting a key]`` in an object."""
    stack: list[list[Any]] = []
    i, n = 0, len(text) if stop is None else min(stop, len(text))

    def path() -> str:
        out = ""
        for frame in stack[:-1] if container and stack else stack:
            if len(frame) == 1:
                out += f"[{frame[0]}]"
            elif frame[0] is not None and not frame[2]:
                out += f".{frame[0]}" if out else str(frame[0])
        return out

    while True:
        space = _SPACE.match(text, i)
        assert space is not None  # the pattern matches the empty string
        i = space.end()
        if i >= n:
            return n, path(), None
        ch, top = text[i], (stack[-1] if stack else None)
        if ch in "{[":
            stack.append([None, set(), True] if ch == "{" else [0])
            i += 1
        elif ch in "}]":
            if stack:
                stack.pop()
            i += 1
        elif ch == ",":
            if top is not None and len(top) == 1:
                top[0] += 1
            elif top is not None:
                top[0], top[2] = None, True
            i += 1
        elif ch == ":":
            if top is not None and len(top) == 3:
                top[2] = False
            i += 1
        elif ch == '"':
            try:
                value, end = json.decoder.scanstring(text, i + 1)  # type: ignore[attr-defined]  # typeshed omits it
            except ValueError:
                return i, path(), None
            if top is not None and len(top) == 3 and top[2]:
                if value in top[1]:
                    top[0] = value
                    top[2] = False
                    return i, path(), f"key {value!r} appears twice in one object"
                top[0] = value
                top[1].add(value)
            i = end
        else:
            m = _LITERAL.match(text, i)
            if m is None:
                return i, path(), None
            if m.group() in _CONSTANTS:
                return i, path(), f"{m.group()} is not a number in JSON"
            i = m.end()


def _syntax_problem(text: str, exc: json.JSONDecodeError, what: str) -> Problem:
    trailing = text[:exc.pos].rstrip().endswith(",") and text[exc.pos:exc.pos + 1] in ("}", "]")
    _, where, _ = _locate(text, exc.pos, container=trailing)
    message = f"a comma before {text[exc.pos]!r} (trailing commas are not JSON)" if trailing else exc.msg
    return Problem(where, f"the {what} is not JSON: {message} at {_line_column(text, exc.pos)}")


_BRACKET_OR_STRING = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{}]')


def _too_deep(text: str, what: str) -> Problem:
    """Where the nesting is deepest (json gives up on deep nesting with a RecursionError)."""
    depth, deepest, at = 0, 0, 0
    for m in _BRACKET_OR_STRING.finditer(text):
        ch = m.group()
        if ch in "[{":
            depth += 1
            if depth > deepest:
                deepest, at = depth, m.start()
        elif ch in "]}":
            depth -= 1
    return Problem("", f"the {what} nests arrays and objects too deeply ({deepest} levels at {_line_column(text, at)})")


def parse_json(text: str | bytes, what: str = "file") -> Any:
    """Strict JSON: NaN, Infinity and repeated keys are errors, as is an empty document.

    Every syntax error names its line and column and, where it can, the field it is in (``links[0].weight``)."""
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as exc:
            raw = exc.object
            line = raw.count(b"\n", 0, exc.start) + 1
            column = exc.start - raw.rfind(b"\n", 0, exc.start)
            raise NetworkError([Problem("", f"the {what} is not UTF-8 text ({exc.reason} at byte {exc.start}, "
                                            f"line {line} column {column})")]) from None
    if not text.strip():
        raise NetworkError([Problem("", f"the {what} is empty")])
    try:
        return json.loads(text, parse_constant=_reject_constant, object_pairs_hook=_no_duplicate_keys)
    except json.JSONDecodeError as exc:
        raise NetworkError([_syntax_problem(text, exc, what)]) from None
    except RecursionError:
        raise NetworkError([_too_deep(text, what)]) from None
    except _StrictJsonError as exc:
        pos, where, fault = _locate(text)
        raise NetworkError([Problem(where, f"the {what} is not valid JSON: {fault or exc} at "
                                           f"{_line_column(text, pos)}")]) from None


# Upgrades of older format versions, each to the next one: {from_version: function of the data}.
# Version 1 is the first version of the format, so there is none yet. A version 2 would add
# {1: _version_1_to_2}, raise VERSION, and keep every older file loading.
UPGRADES: dict[int, Callable[[dict[str, Any]], dict[str, Any]]] = {}


def upgrade(data: dict[str, Any]) -> dict[str, Any]:
    """Data of an older format version brought to the current one, one version at a time.

    A newer version, or an older one without an upgrade, is left for the model to refuse by name."""
    version = data.get("version")
    if not isinstance(version, int) or isinstance(version, bool) or version >= VERSION or version not in UPGRADES:
        return data
    while version < VERSION:
        if version not in UPGRADES:
            raise NetworkError([Problem("version", f"no upgrade from version {version} (this finegrain reads "
                                                   f"version {VERSION})")])
        data = UPGRADES[version](dict(data))
        version += 1
        if data.get("version") != version:
            raise NetworkError([Problem("version", f"the upgrade to version {version} did not produce it")])
    return data


@contextmanager
def without_cyclic_gc():
    """Python's cyclic collector off while a big network becomes objects (or arrays): it would otherwise
    rescan every object made so far again and again (two thirds of the time of a 100,000-unit file; a
    full pass over a loaded network's millions of objects takes half a second). The objects made have
    no cycles; the collector runs as before afterwards."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def validate_model(model: type[BaseModel], data: Any, what: str = "network") -> Any:
    """Validate plain data against one of the format's models (upgraded first), raising ``NetworkError``."""
    if not isinstance(data, dict):
        raise NetworkError([Problem("", f"a {what} must be a JSON object, not {type(data).__name__}")])
    data = upgrade(data)
    try:
        with without_cyclic_gc():
            return model.model_validate(data)
    except ValidationError as err:
        raise NetworkError(problems_from_validation_error(err)) from None


def validate_network(data: Any) -> Network:
    return validate_model(Network, data)


def parse_network(text: str | bytes) -> Network:
    """The ``Network`` in a file's text (``str`` or ``bytes``); raises ``NetworkError`` naming every problem.
    A valid current-version file takes the fast path (``fastload.py``); any other text takes the plain one."""
    with without_cyclic_gc():
        return fast_parse_network(text) or plain_parse_network(text)


def plain_parse_network(text: str | bytes) -> Network:
    """``parse_network`` without the fast path: strict JSON, then the models and the rules."""
    with without_cyclic_gc():
        return validate_network(parse_json(text))


def _load(path: str | Path, parse: Any) -> Any:
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise NetworkError([Problem("", f"cannot read: {exc.strerror}")], source=str(path)) from None
    try:
        return parse(raw)
    except NetworkError as err:
        raise NetworkError(err.problems, source=str(path)) from None


def load_network(path: str | Path) -> Network:
    """Read and validate the network file at ``path``; return the ``Network``. Raises ``NetworkError`` (naming the
    file and every problem) for an invalid file, also when the file cannot be read."""
    return _load(path, parse_network)


def network_to_data(net: Network) -> dict[str, Any]:
    """The network as plain JSON data, with only the fields it was given."""
    return net.model_dump(mode="json", exclude_unset=True)


def dump_network(net: Network) -> str:
    """The canonical text of ``net`` as a network file (format v1, two-space indent, a final newline); what
    ``parse_network`` reads back equal."""
    return json.dumps(network_to_data(net), indent=2, ensure_ascii=False) + "\n"


def network_json_schema() -> dict[str, Any]:
    schema = Network.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "finegrain behavior network, format version 1"
    return schema


def dump_json_schema() -> str:
    return json.dumps(network_json_schema(), indent=2, sort_keys=True) + "\n"


_MERGED = ("behaviors", "groups", "units", "links")


def merge_fragment_data(base: dict[str, Any], fragment: dict[str, Any]) -> dict[str, Any]:
    """Plain data of ``base`` with the fragment's behaviors, groups, units and links appended."""
    out = dict(base)
    for key in _MERGED:
        out[key] = list(base.get(key, [])) + list(fragment.get(key, []))
    return out


def merge_fragment(net: Network, fragment: Fragment | dict[str, Any]) -> Network:
    """A new network: ``net`` with the fragment merged in, validated as a whole.

    Raises ``NetworkError`` (paths name the merged network) and leaves ``net`` as it was.
    """
    frag = fragment if isinstance(fragment, Fragment) else validate_model(Fragment, fragment, what="fragment")
    return validate_network(merge_fragment_data(network_to_data(net), frag.model_dump(mode="json", exclude_unset=True)))


def load_fragment(path: str | Path) -> Fragment:
    """Read and check a fragment file (its links are checked once it is merged)."""
    return _load(path, lambda raw: validate_model(Fragment, parse_json(raw), what="fragment"))


def dump_fragment(frag: Fragment) -> str:
    return json.dumps(frag.model_dump(mode="json", exclude_unset=True), indent=2, ensure_ascii=False) + "\n"
