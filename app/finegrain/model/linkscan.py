"""The links of a network file read straight from its text into arrays, in one compiled pass.

Made as Python objects first (msgspec structs, two new strings each), a million links cost more than the
whole target of a load; this pass reads the text of the ``links`` array (already checked to be JSON by
msgspec) and finds each end among the unit ids by a hash of its bytes, compared byte by byte, with no
object per link. It takes only the plain shape (objects with exactly the keys ``source``, ``target`` and
``weight``, each once; no meta); anything else makes it give up (``None``) and the caller reads the
links the slower way. The weights' text is handed to msgspec in one piece, so that numbers are read and
range-checked as everywhere else.
"""

from __future__ import annotations

from typing import Annotated, Union

import msgspec
import numpy as np

_RANGE = msgspec.Meta(ge=-1, le=1)
_WEIGHTS = msgspec.json.Decoder(list[Union[Annotated[int, _RANGE], Annotated[float, _RANGE]]])

try:
    from numba import njit
except ImportError as exc:  # the first of our modules to import numba (every room imports the model)
    raise ImportError(f"finegrain needs numba, a dependency of the package, which does not import here ({exc}); "
                      "install the package with its dependencies: python -m pip install -e .") from exc

# Bytes of JSON text.
_QUOTE, _COLON, _COMMA, _LBRACE, _RBRACE, _LBRACKET, _RBRACKET, _BACKSLASH = 34, 58, 44, 123, 125, 91, 93, 92
_SOURCE, _TARGET, _WEIGHT = b"source", b"target", b"weight"
_POW10 = np.array([10.0 ** k for k in range(23)])  # exact: 10**22 is the largest power of ten a double holds

@njit(cache=True, inline="always")
def _space(c):
    return c == 32 or c == 10 or c == 13 or c == 9

@njit(cache=True, inline="always")
def _skip(buf, i):
    """The first position from ``i`` that is not white space."""
    while i < buf.size and _space(buf[i]):
        i += 1
    return i

@njit(cache=True)
def _hash(buf, lo, hi):
    """FNV-1a of ``buf[lo:hi]``, and its first 16 bytes as two words (little-endian, zeros after)."""
    h = np.uint64(14695981039346656037)
    w0 = np.uint64(0)
    w1 = np.uint64(0)
    for i in range(lo, hi):
        c = np.uint64(buf[i])
        h = (h ^ c) * np.uint64(1099511628211)
        k = i - lo
        if k < 8:
            w0 |= c << np.uint64(8 * k)
        elif k < 16:
            w1 |= c << np.uint64(8 * (k - 8))
    return h, w0, w1

@njit(cache=True)
def _table(id_bytes, id_off):
    """An open-addressing table of the unit ids by their hash, one record of 32 bytes a slot (hash,
    unit index and length, the first 16 bytes): finding an id of up to 16 bytes reads one record, a cache
    line at most, where a table of indices beside the ids' text reads three places far apart."""
    n = id_off.size - 1
    size = 16
    while size < n + n // 4:
        size *= 2
    table = np.zeros((size, 4), dtype=np.uint64)  # unit + 1 in the low half of [1]: 0 is an empty slot
    mask = np.uint64(size - 1)
    for u in range(n):
        h, w0, w1 = _hash(id_bytes, id_off[u], id_off[u + 1])
        slot = h & mask
        while table[slot, 1] != 0:
            slot = (slot + np.uint64(1)) & mask
        table[slot, 0] = h
        table[slot, 1] = np.uint64(u + 1) | (np.uint64(id_off[u + 1] - id_off[u]) << np.uint64(32))
        table[slot, 2] = w0
        table[slot, 3] = w1
    return table

@njit(cache=True)
def _find(buf, lo, hi, table, id_bytes, id_off):
    """The unit whose id is ``buf[lo:hi]``, or -1."""
    mask = np.uint64(table.size // 4 - 1)
    h, w0, w1 = _hash(buf, lo, hi)
    length = np.uint64(hi - lo)
    slot = h & mask
    while True:
        rec = table[slot, 1]
        if rec == 0:
            return -1
        if table[slot, 0] == h and rec >> np.uint64(32) == length and table[slot, 2] == w0 \
                and table[slot, 3] == w1:
            u = np.int64(rec & np.uint64(0xFFFFFFFF)) - 1
            same = True
            for k in range(16, hi - lo):  # the bytes past the first 16
                if id_bytes[id_off[u] + k] != buf[lo + k]:
                    same = False
                    break
            if same:
                return u
        slot = (slot + np.uint64(1)) & mask

@njit(cache=True)
def _resolve(buf, end_at, end_len, table, id_bytes, id_off, unit):
    """The unit of each end found by ``_scan``; False if one is no unit id. Apart from the scan, so that
    the lookups (a cache miss each, in random order) do not wait for one another."""
    for k in range(unit.size):
        u = _find(buf, end_at[k], end_at[k] + end_len[k], table, id_bytes, id_off)
        if u < 0:
            return False
        unit[k] = u
    return True

@njit(cache=True)
def key_colons(buf):
    """``fastload._key_colons`` in one pass: colons whose previous character, white space aside, is a
    quote; -1 when the text has a backslash."""
    n = 0
    for i in range(buf.size):
        c = buf[i]
        if c == _BACKSLASH:
            return -1
        if c == _COLON:
            j = i - 1
            while j >= 0 and _space(buf[j]):
                j -= 1
            if j >= 0 and buf[j] == _QUOTE:
                n += 1
    return n

@njit(cache=True)
def _key(buf, lo, hi, keys):
    """Which of the three keys (rows of ``keys``) ``buf[lo:hi]`` is (0, 1, 2), else -1."""
    if hi - lo != 6:
        return -1
    for code in range(3):
        same = True
        for k in range(6):
            if buf[lo + k] != keys[code, k]:
                same = False
                break
        if same:
            return code
    return -1

@njit(cache=True)
def _number(buf, lo, hi):
    """(True, value) of the JSON number ``buf[lo:hi]`` when it has at most 19 significant digits making at
    most 2**53 and a decimal exponent within 22: then the value is one correctly rounded product or
    quotient of two doubles that are exact, as every correct reader gives it (Clinger's fast path);
    else (False, 0). The text is valid JSON (msgspec checked it)."""
    i = lo
    neg = buf[i] == 45
    if neg:
        i += 1
    m = np.uint64(0)
    digits, e = 0, 0
    seen_point = False
    while i < hi:
        c = buf[i]
        if c == 46:
            seen_point = True
        elif 48 <= c <= 57:
            if m != 0 or c != 48:
                digits += 1
                if digits > 19:
                    return False, 0.0
                m = m * np.uint64(10) + np.uint64(c - 48)
            if seen_point:
                e -= 1
        else:
            break
        i += 1
    integer = not seen_point and i == hi
    if i < hi:  # an exponent
        i += 1
        exp_neg = buf[i] == 45
        if buf[i] == 45 or buf[i] == 43:
            i += 1
        x = 0
        while i < hi:
            x = x * 10 + (buf[i] - 48)
            if x > 400:
                return False, 0.0
            i += 1
        e += -x if exp_neg else x
    if m == 0:
        v = 0.0
    elif m > np.uint64(2**53) or e > 22 or e < -22:
        return False, 0.0
    elif e >= 0:
        v = float(m) * _POW10[e]
    else:
        v = float(m) / _POW10[-e]
    return True, -v if neg and not (integer and m == 0) else v  # the integer -0 is 0

@njit(cache=True)
def _scan(buf, end_at, end_len, weight_text, weight, is_float, exact, keys):  # long: split, 1.5x as slow (README)
    """Read the links in ``buf`` (a JSON array's text): where the text of link k's source is
    (``end_at[2k]``, ``end_len[2k]``) and of its target (``2k + 1``), its weight (``exact[0]`` False
    when ``_number`` did not read one) and the weight's text, appended to ``weight_text``
    (comma-separated). Returns (links read, bytes of weight text), or (-1, 0) when the text is not of
    the plain shape."""
    n_buf = buf.size
    i, n, w = 0, 0, 0
    i = _skip(buf, i)
    if i >= n_buf or buf[i] != _LBRACKET:
        return -1, 0
    i += 1
    i = _skip(buf, i)
    if i < n_buf and buf[i] == _RBRACKET:
        return 0, 0
    while True:  # one link
        if i >= n_buf or buf[i] != _LBRACE or n >= is_float.size:
            return -1, 0
        i += 1
        seen = 0
        while True:  # one key and its value
            i = _skip(buf, i)
            if i >= n_buf or buf[i] != _QUOTE:
                return -1, 0
            lo = i + 1
            i = lo
            while i < n_buf and buf[i] != _QUOTE and buf[i] != _BACKSLASH:
                i += 1
            key = _key(buf, lo, i, keys)
            if key < 0 or seen & (1 << key):
                return -1, 0  # another key (meta, unknown), or a key repeated
            seen |= 1 << key
            i += 1
            i = _skip(buf, i)
            if i >= n_buf or buf[i] != _COLON:
                return -1, 0
            i += 1
            i = _skip(buf, i)
            if key < 2:
                if i >= n_buf or buf[i] != _QUOTE:
                    return -1, 0
                lo = i + 1
                i = lo
                while i < n_buf and buf[i] != _QUOTE:
                    if buf[i] == _BACKSLASH:
                        return -1, 0
                    i += 1
                end_at[2 * n + key] = lo
                end_len[2 * n + key] = i - lo
                i += 1
            else:
                if i >= n_buf or buf[i] == _QUOTE or buf[i] == _LBRACE or buf[i] == _LBRACKET:
                    return -1, 0  # not a number: the slower way names it
                if w:
                    weight_text[w] = _COMMA
                    w += 1
                frac = False
                lo = i
                while i < n_buf and not (_space(buf[i]) or buf[i] == _COMMA or buf[i] == _RBRACE):
                    c = buf[i]
                    if c == 46 or c == 101 or c == 69:  # . e E: a float, else msgspec reads an int
                        frac = True
                    weight_text[w] = c
                    w += 1
                    i += 1
                is_float[n] = frac
                ok, weight[n] = _number(buf, lo, i)
                if not ok:
                    exact[0] = False
            i = _skip(buf, i)
            if i >= n_buf:
                return -1, 0
            if buf[i] == _COMMA:
                i += 1
                continue
            if buf[i] == _RBRACE:
                i += 1
                break
            return -1, 0
        if seen != 7:
            return -1, 0  # a key missing
        n += 1
        i = _skip(buf, i)
        if i >= n_buf:
            return -1, 0
        if buf[i] == _COMMA:
            i += 1
            i = _skip(buf, i)
            continue
        if buf[i] == _RBRACKET:
            return n, w
        return -1, 0


def colons_outside(raw: bytes, part: msgspec.Raw) -> int | None:
    """``fastload._key_colons`` of ``raw`` without the text of ``part`` (a piece of it), or None."""
    whole = np.frombuffer(raw, dtype=np.uint8)
    piece = np.frombuffer(part, dtype=np.uint8)
    at = piece.__array_interface__["data"][0] - whole.__array_interface__["data"][0]
    if not (0 <= at and at + piece.size <= whole.size):
        return None  # not a piece of raw's memory (if it is, it is that text)
    before, after = key_colons(whole[:at]), key_colons(whole[at + piece.size:])
    return None if before < 0 or after < 0 else before + after


def scan_links(text: bytes | memoryview | msgspec.Raw, ids: list[str]) -> tuple[np.ndarray, np.ndarray,
                                                                                  np.ndarray, np.ndarray] | None:
    """The links in ``text`` (the JSON text of a ``links`` array) as (source, target, weight, integral)
    arrays, ends as indices into ``ids`` (distinct); None if the text is not of the plain shape, an end is not
    one of ``ids`` or a weight is not a number in [-1, 1]."""
    buf = np.frombuffer(text, dtype=np.uint8)
    try:
        encoded = [u.encode("utf-8") for u in ids]
    except UnicodeEncodeError:
        return None
    id_bytes = np.frombuffer(b"".join(encoded), dtype=np.uint8)
    id_off = np.zeros(len(ids) + 1, dtype=np.int64)
    np.cumsum(np.fromiter(map(len, encoded), dtype=np.int64, count=len(ids)), out=id_off[1:])
    cap = buf.size // 38 + 1  # the shortest link, {"source":"a","target":"b","weight":0}, takes 38 bytes
    end_at = np.empty(2 * cap, dtype=np.int64)
    end_len = np.empty(2 * cap, dtype=np.int64)
    is_float = np.empty(cap, dtype=np.bool_)
    weight = np.empty(cap, dtype=np.float64)
    exact = np.ones(1, dtype=np.bool_)
    weight_text = np.empty(buf.size + 2, dtype=np.uint8)
    keys = np.frombuffer(_SOURCE + _TARGET + _WEIGHT, dtype=np.uint8).reshape(3, 6)
    n, w = _scan(buf, end_at, end_len, weight_text, weight, is_float, exact, keys)
    if n < 0:
        return None
    unit = np.empty(2 * n, dtype=np.intp)
    if not _resolve(buf, end_at, end_len, _table(id_bytes, id_off), id_bytes, id_off, unit):
        return None
    if exact[0]:
        weights = weight[:n].copy()
        if not ((weights >= -1) & (weights <= 1)).all():
            return None
    else:  # a number _number does not read: msgspec reads them all
        try:
            weights = np.array(_WEIGHTS.decode(b"[" + weight_text[:w].tobytes() + b"]"), dtype=np.float64)
        except (msgspec.DecodeError, msgspec.ValidationError):
            return None
        if weights.size != n:
            return None
    return unit[0::2].copy(), unit[1::2].copy(), weights, ~is_float[:n]
