"""Orders in plain English -> goals: the parsing half of the decision module the thesis leaves
as future work (7.3; the flow of fig. 6.1 starts from "an order").

`parse_order(text) -> Order` parses the text with the LALR(1) grammar `order_grammar.lark`
(lark) into a tuple of `Goal` (``action``, ``object``): "stand up, walk to the door and open
it" -> stand_up, walk_to(door), open(door). Polite and ordering variants ("please get up and go
to the door", "go to the door, then open it", "could you open the door?") and synonyms (get up /
rise; go / walk / move / head; the door / door) give the same goals; "it" names the last object
named before it. The grammar knows verbs and objects the robot has no skill for ("sit down",
"close the window"): they parse, and the planner (`hoap_drake.planning.skills`) refuses them
with the reason.

Every error is an `OrderError` on one line: a word outside the vocabulary (the grammar's
terminals) is named with its position and the nearest known word (rapidfuzz); known words in an
order the grammar does not accept name the word and what was expected there.

The orders the grammar accepts, and why it is a grammar rather than keywords: docs/orders.md
"""

from __future__ import annotations

import dataclasses
import functools
import re
from pathlib import Path

from lark import Lark, Token, Transformer
from lark.exceptions import UnexpectedEOF, UnexpectedInput, UnexpectedToken, VisitError

from hoap_drake.errors import OrderError

__all__ = ["ACTIONS", "OBJECTS", "Goal", "Order", "parse_order", "vocabulary", "GRAMMAR_FILE"]

#: The grammar (package data).
GRAMMAR_FILE = Path(__file__).with_name("order_grammar.lark")
#: The actions an order can ask for (the grammar's command rules).
ACTIONS = ("stand_up", "sit_down", "walk_to", "open", "close", "pick_up", "stop")
#: The objects the grammar knows (its nouns); which exist is the World's business.
OBJECTS = ("door", "window", "chair", "table", "box", "bucket", "wall", "knob")
#: How an action reads in a message ("cannot sit down: ...").
_VERB_PHRASES = {"stand_up": "stand up", "sit_down": "sit down", "walk_to": "walk to",
                 "open": "open", "close": "close", "pick_up": "pick up", "stop": "stop"}
#: Words and punctuation of the text, in order (anything else is one unknown character).
_WORD = re.compile(r"[A-Za-z]+|[,;.!?]|\S")
#: How an expected terminal is described in a parse error.
_CATEGORIES = (
    ("a verb (stand up, get up, rise, walk / go / move / head to, approach, open, sit down, "
     "close, pick up)", {"STAND", "GET", "RISE", "SIT", "TAKE", "WALK", "GO", "MOVE", "HEAD",
                         "COME", "STEP", "APPROACH", "OPEN", "CLOSE", "SHUT", "PICK", "GRAB",
                         "STOP", "HALT"}),
    ("an object (the door, the chair, the window, ..., it)", set(n.upper() for n in OBJECTS)
     | {"IT", "THE"}),
    ("a connective (',', 'and', 'then', 'after that', ...) or the end of the order",
     {"COMMA", "SEMICOLON", "AND", "THEN", "NEXT", "FINALLY", "AFTERWARDS", "AFTER", "ALSO",
      "DOT", "BANG", "QMARK"}),
)


@dataclasses.dataclass(frozen=True)
class Goal:
    """One command of an order.

    Attributes:
        action: one of `ACTIONS`.
        object: the object's noun (one of `OBJECTS`), or None for an action without one
            (stand_up, sit_down, stop).
        words: the command's own words as written, e.g. "get up", "go to the door".
    """

    action: str
    object: str | None = None
    words: str = ""

    def phrase(self) -> str:
        """How the goal reads in a message: "sit down", "open the window"."""
        verb = _VERB_PHRASES[self.action]
        return verb if self.object is None else f"{verb} the {self.object}"

    def key(self) -> tuple:
        """(action, object): what two variants of an order must agree on."""
        return (self.action, self.object)

    def to_dict(self) -> dict:
        return {"action": self.action, "object": self.object, "words": self.words}


@dataclasses.dataclass(frozen=True)
class Order:
    """An order's text and its goals, in the order given."""

    text: str
    goals: tuple

    def keys(self) -> tuple:
        return tuple(g.key() for g in self.goals)

    def to_dict(self) -> dict:
        return {"text": self.text, "goals": [g.to_dict() for g in self.goals]}


@functools.lru_cache(maxsize=1)
def _parser() -> Lark:
    return Lark(GRAMMAR_FILE.read_text(), parser="lalr", lexer="basic",
                propagate_positions=True, maybe_placeholders=False)


@functools.lru_cache(maxsize=1)
def vocabulary() -> frozenset:
    """Every word the grammar knows (its string terminals that are words)."""
    words = set()
    for t in _parser().terminals:
        if t.pattern.type == "str" and t.pattern.value.isalpha():
            words.add(t.pattern.value)
    return frozenset(words)


def _suggestion(word: str) -> str | None:
    from rapidfuzz import fuzz, process

    best = process.extractOne(word, sorted(vocabulary()), scorer=fuzz.ratio, score_cutoff=60)
    return None if best is None else best[0]


def _understood() -> str:
    return ('I understand orders such as "stand up, walk to the door and open it": the verbs '
            "stand up / get up / rise, walk / go / move / head to, approach, open, sit down, "
            "close, pick up; the objects " + ", ".join(OBJECTS) + "; it; please / could you; "
            "and / then / after that")


class _ToGoals(Transformer):
    """The parse tree -> goals; "it" becomes the last object named before it."""

    def __init__(self, text: str):
        super().__init__()
        self._text = text
        self._last_object = None

    def _words(self, tree_meta) -> str:
        return self._text[tree_meta.start_pos:tree_meta.end_pos]

    def object(self, children):
        token = children[-1]
        if token.type == "IT":
            if self._last_object is None:
                raise OrderError(f"order {self._text!r}: 'it' (column {token.column}) names "
                                 "no object said before it; name the object, e.g. 'open the "
                                 "door'")
            return self._last_object
        self._last_object = str(token).lower()
        return self._last_object

    def _goal(self, action, children, meta):
        objects = [c for c in children if isinstance(c, str) and not isinstance(c, Token)]
        return Goal(action, objects[0] if objects else None, self._words(meta))

    def __default__(self, data, children, meta):
        name = str(data)
        if name in ACTIONS:
            return self._goal(name, children, meta)
        return super().__default__(data, children, meta)

    def start(self, children):
        return tuple(c for c in children if isinstance(c, Goal))


def _tokens(text: str) -> list[tuple[str, int]]:
    """(word or punctuation, 1-based column) of the text."""
    return [(m.group(0), m.start() + 1) for m in _WORD.finditer(text)]


def _expected(names) -> str:
    names = set(names)
    parts = [label for label, members in _CATEGORIES if names & members]
    if not parts:
        values = {t.name: t.pattern.value for t in _parser().terminals}
        shown = sorted(values[n] for n in names if n in values)
        parts = [", ".join(f"'{w}'" for w in shown[:8]) or "the end of the order"]
    return " or ".join(parts)


def parse_order(text: str) -> Order:
    """Parses an order (module docstring); OrderError on one line if it does not parse."""
    if not isinstance(text, str):
        raise OrderError(f"an order must be text, got {type(text).__name__}")
    shown = " ".join(text.split())
    if not shown:
        raise OrderError("empty order; " + _understood())
    known = vocabulary()
    for k, (word, column) in enumerate(_tokens(shown), start=1):
        if word.isalpha() and word.lower() not in known or not (word.isalpha()
                                                               or word in ",;.!?"):
            hint = _suggestion(word.lower()) if word.isalpha() else None
            did = f"; did you mean '{hint}'?" if hint else ";"
            what = "word" if word.isalpha() else "character"
            raise OrderError(f"order {shown!r}: unknown {what} '{word}' (word {k}, column "
                             f"{column}){did} {_understood()}")
    lowered = shown.lower()
    try:
        tree = _parser().parse(lowered)
    except UnexpectedEOF as e:
        raise OrderError(f"order {shown!r}: ends too early; expected {_expected(e.expected)} "
                         "at the end") from None
    except UnexpectedToken as e:
        if e.token.type == "$END":
            raise OrderError(f"order {shown!r}: ends too early; expected "
                             f"{_expected(e.expected)} at the end") from None
        word_index = sum(1 for _, c in _tokens(shown) if c <= e.column)
        word = shown[e.pos_in_stream:e.pos_in_stream + len(e.token)]
        raise OrderError(f"order {shown!r}: did not expect '{word}'"
                         f" (word {word_index}, column {e.column}); expected "
                         f"{_expected(e.expected)} there") from None
    except UnexpectedInput as e:
        raise OrderError(f"order {shown!r}: cannot read it at column {e.column}; "
                         f"{_understood()}") from None
    try:
        goals = _ToGoals(shown).transform(tree)
    except VisitError as e:
        if isinstance(e.orig_exc, OrderError):
            raise e.orig_exc from None
        raise
    return Order(shown, goals)
