"""Shared pieces of the fuzz suite (issue 17): the budget, mutation strategies and the one
property every reader must have.

Every reader, given a malformed file, returns a valid object or raises one of the project's
own errors (a ``HoapDrakeError``) naming the file; never another exception type, never a
hang. The budget is fixed: ``derandomize=True`` (the examples follow from the test's source,
the same on every machine and run), no example database, a fixed ``max_examples`` per test.
"""

from __future__ import annotations

import contextlib
import json
import re
import signal
import threading

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from hoap_drake.errors import HoapDrakeError

#: Longest a reader may take on one example before it counts as a hang, s.
HANG_S = 30


def fuzz_settings(max_examples: int):
    """The suite's settings: derandomised, fixed example count, no deadline (a loaded CI
    machine is slow, not wrong; hangs are caught by `no_hang` instead), no database."""
    return settings(max_examples=max_examples, derandomize=True, deadline=None, database=None,
                    print_blob=False,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.function_scoped_fixture])


@contextlib.contextmanager
def no_hang(seconds: float = HANG_S, what: str = "the reader"):
    """Fails (AssertionError) if the block runs longer than `seconds` (SIGALRM, main thread)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def expired(signum, frame):
        raise AssertionError(f"{what} hung: no answer after {seconds} s")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def loads_or_names(read, names, kind):
    """``read()``'s result if it is a `kind`; None if it raised a HoapDrakeError whose message
    holds one of `names` (the file, or its folder). Any other exception propagates (the test
    fails with it); an error naming no file fails."""
    with no_hang():
        try:
            out = read()
        except HoapDrakeError as e:
            message = str(e)
            assert "\n" not in message.strip(), f"a multi-line message: {message!r}"
            assert any(str(n) in message for n in names), \
                f"{type(e).__name__} names none of {[str(n) for n in names]}: {message}"
            return None
    assert isinstance(out, kind), f"returned {type(out).__name__}, not {kind.__name__}"
    return out


#: Values hostile to number and text parsers.
NASTY = ["", " ", "nan", "-nan", "NaN", "inf", "-inf", "Infinity", "1e400", "-1e400", "1e-400",
         "0", "-0", "-1", "1", "2", "65535", "-32768", "9" * 40, "-" + "9" * 40, "0x10", "1_0",
         "1,5", "abc", "[]", "{}", "[1, 2]", "null", "true", "~", "\x00", "\u00e9", "\u0663",
         "\ufeff", ";", ",", "\t", '"', "'", "<", ">", "&", "&amp;", "]]>", "--", "#", "!!binary",
         "*a", "&a", "%", "{{", "}}", "\\", "\r", "\u2028"]

#: Numbers at and past the edges of int16 / int64 / float64, and odd spellings of numbers.
EXTREME = ["0", "-0", "0.0", "-1", "1", "32767", "32768", "-32769", "65536", "2147483648",
           "9223372036854775807", "9223372036854775808", "-9223372036854775809", "9" * 25,
           "1" + "0" * 400, "1e308", "1.8e308", "-1.8e308", "4.9e-324", "1e-400", "nan", "inf",
           "-inf", "+5", "5.", ".5", "1e5", "0005", "1.5", "-2.5", "\u0663"]

token = st.one_of(st.sampled_from(NASTY), st.text(max_size=6),
                  st.integers(-10**20, 10**20).map(str), st.floats().map(repr))
number = st.one_of(st.sampled_from(EXTREME), st.integers().map(str), st.floats().map(repr))

_TOKEN = re.compile(r"[-+0-9.eE]+|[A-Za-z_]+|\S")
_NUMBER = re.compile(r"[-+]?[0-9][-+0-9.eE]*")


@st.composite
def mutated_text(draw, text: str, max_ops: int = 3) -> str:
    """`text` after 1..`max_ops` of: a token replaced (by anything, or a number by an extreme
    number), a line deleted, duplicated or swapped with another, the text cut, text
    inserted."""
    for _ in range(draw(st.integers(1, max_ops))):
        op = draw(st.sampled_from(["token", "token", "number", "number", "delete", "duplicate",
                                   "swap", "cut", "insert"]))
        lines = text.split("\n")
        if op in ("token", "number"):
            pattern, values = (_TOKEN, token) if op == "token" else (_NUMBER, number)
            spans = [m.span() for m in pattern.finditer(text)]
            if spans:
                a, b = spans[draw(st.integers(0, len(spans) - 1))]
                text = text[:a] + draw(values) + text[b:]
        elif op in ("delete", "duplicate", "swap") and lines:
            i = draw(st.integers(0, len(lines) - 1))
            if op == "delete":
                del lines[i]
            elif op == "duplicate":
                lines.insert(i, lines[i])
            else:
                j = draw(st.integers(0, len(lines) - 1))
                lines[i], lines[j] = lines[j], lines[i]
            text = "\n".join(lines)
        elif op == "cut":
            text = text[:draw(st.integers(0, len(text)))]
        else:
            p = draw(st.integers(0, len(text)))
            text = text[:p] + draw(st.text(max_size=12)) + text[p:]
    return text


@st.composite
def numbers_replaced(draw, text: str, max_ops: int = 3) -> str:
    """`text` with 1..`max_ops` of its numbers replaced by extreme or oddly spelled ones."""
    for _ in range(draw(st.integers(1, max_ops))):
        spans = [m.span() for m in _NUMBER.finditer(text)]
        if not spans:
            break
        a, b = spans[draw(st.integers(0, len(spans) - 1))]
        text = text[:a] + draw(number) + text[b:]
    return text


json_value = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-10**20, 10**20),
              st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(NASTY),
              st.text(max_size=6)),
    lambda children: st.one_of(st.lists(children, max_size=4),
                               st.dictionaries(st.text(max_size=6), children, max_size=3)),
    max_leaves=6)


def _paths(value, prefix=()):
    yield prefix
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(value, list):
        for k, v in enumerate(value):
            yield from _paths(v, prefix + (k,))


@st.composite
def mutated_json(draw, data, max_ops: int = 2) -> str:
    """The JSON text of `data` with 1..`max_ops` fields set to any JSON value or removed (or,
    one time in five, the text itself mutated)."""
    if draw(st.integers(0, 4)) == 0:
        return draw(mutated_text(json.dumps(data, indent=1)))
    data = json.loads(json.dumps(data))
    for _ in range(draw(st.integers(1, max_ops))):
        paths = [p for p in _paths(data) if p]
        if not paths:
            data = draw(json_value)
            continue
        path = draw(st.sampled_from(paths))
        parent = data
        for key in path[:-1]:
            parent = parent[key]
        if draw(st.booleans()) and isinstance(parent, dict):
            del parent[path[-1]]
        else:
            parent[path[-1]] = draw(json_value)
    return json.dumps(data, allow_nan=True)
