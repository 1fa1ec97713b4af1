"""One declaration per scenario setting: its type, unit, default, allowed values and meaning, together.

A table of a scenario is a frozen dataclass whose fields are declared with
:func:`setting`::

    P: int = setting(10, "steps", "prediction horizon", rule=whole_at_least(1), range="1..500, >= m")

From that one declaration come the checks of a value (:func:`parse_table`:
its type, then its rule, with a one-line message naming the key), the
scenario reference (:mod:`cosim.config.schema`, ``docs/scenarios.md``),
``cosim show`` and the tests that hold every documented range to the code
(:meth:`Rule.edges`). What spans fields (``P >= m``) stays in the table's
``validate``.

Why not pydantic: these tables are frozen dataclasses that the whole project
passes around, hashes into run identities (``dataclasses.asdict``) and
replaces (``dataclasses.replace``); every refusal is one line that names the
dotted key and gets a "did you mean", as the rest of the command line does;
and a refusal imports no library beyond the standard one (a test holds
``cosim run`` refusals to that). Field metadata with one checker gives the
same single declaration without a second object model.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

from sprayer_cosim.cosim.errors import ScenarioError, did_you_mean

#: the kinds of value a setting takes, and how docs/scenarios.md names them
KINDS = {
    "float": "float",
    "int": "int",  # a whole number (an integer in TOML; 2.0 is refused)
    "whole": "int",  # a whole number, 2.0 accepted as 2
    "string": "string",
    "bool": "bool",
    "floats": "list of floats",
}


def finite(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


@dataclasses.dataclass(frozen=True)
class Rule:
    """The values a setting allows: ``ok(value)``; ``says`` completes "KEY must be ..." in a refusal, ``doc`` is the
    range column of docs/scenarios.md; ``outside`` and ``inside`` are values just outside and inside it (for the test
    that holds every documented range to the code)."""

    doc: str
    says: str
    ok: Callable[[Any], bool]
    outside: tuple = ()
    inside: tuple = ()

    def edges(self) -> list[tuple[Any, Any]]:
        return list(zip(self.outside, self.inside, strict=True))


def positive(says: str = "a positive number") -> Rule:
    return Rule("> 0", says, lambda v: finite(v) and v > 0, (0.0,), (1e-3,))


def at_least(low: float, says: str = "", doc: str = "") -> Rule:
    """>= low; ``says`` and ``doc`` name what the bound means (``">= 0 (0: none)"``)."""
    text = f">= {low:g}"
    return Rule(doc or text, says or text, lambda v: finite(v) and v >= low, (low - 0.01,), (low,))


def whole_at_least(low: int, says: str = "", doc: str = "") -> Rule:
    text = f">= {low}"
    return Rule(doc or text, says or f"an integer {text}", lambda v: v >= low, (low - 1,), (low,))


def interval(low: float, high: float, closed: str = "[]", says: str = "") -> Rule:
    """A number in an interval: ``closed`` says which ends belong to it ("[]", "(]", "[)", "()")."""
    left, right = closed
    text = f"{left}{low:g}, {high:g}{right}"

    def ok(v: Any) -> bool:
        if not finite(v):
            return False
        return (v >= low if left == "[" else v > low) and (v <= high if right == "]" else v < high)

    outside = (low if left == "(" else low - 0.01, high if right == ")" else high + 0.01)
    inside = (high if right == "]" else high - 0.01, low if left == "[" else low + 0.01)
    return Rule(text, says or f"in {text}", ok, outside, inside)


def one_of(*choices: Any, says: str = "") -> Rule:
    quoted = [repr(c) for c in choices]
    text = says or (" or ".join(quoted) if len(quoted) <= 2 else ", ".join(quoted[:-1]) + " or " + quoted[-1])
    numbers = all(isinstance(c, int) for c in choices)
    outside = (min(choices) - 1,) if numbers else ("no-such",)
    return Rule(", ".join(str(c) for c in choices), text, lambda v: v in choices, outside, (choices[0],))


def each(rule: Rule, lengths: Sequence[int], says: str, doc: str = "") -> Rule:
    """A list of numbers, each within ``rule``: of one of ``lengths`` (any length where empty; the table's
    ``validate`` then checks it)."""
    n = lengths[0] if lengths else 3
    return Rule(
        doc or f"{rule.doc} each",
        says,
        lambda v: (not lengths or len(v) in lengths) and all(rule.ok(x) for x in v),
        tuple(tuple([o] * n) for o in rule.outside),
        tuple(tuple([i] * n) for i in rule.inside),
    )


@dataclasses.dataclass(frozen=True)
class Spec:
    """A setting's declaration (see :func:`setting`)."""

    kind: str
    unit: str
    doc: str
    rule: Rule | None
    range: str  # the range column of docs/scenarios.md (the rule's, or one that names other settings too)
    type_text: str


def setting(
    default: Any,
    unit: str,
    doc: str,
    *,
    kind: str = "",
    rule: Rule | None = None,
    range: str = "",
    type_text: str = "",
):
    """A dataclass field of a scenario table: its default, unit, meaning, kind of value and the values it allows.

    ``kind`` defaults from the default's type (a tuple is ``floats``); ``range`` (for the docs) defaults to the
    rule's; ``type_text`` (for the docs) to the kind's name.
    """
    if not kind:
        kind = {bool: "bool", int: "int", float: "float", str: "string", tuple: "floats"}[type(default)]
    if kind not in KINDS:
        raise ValueError(f"unknown kind {kind!r}")
    spec = Spec(kind, unit, doc, rule, range or (rule.doc if rule else ""), type_text or KINDS[kind])
    return dataclasses.field(default=default, metadata={"spec": spec})


def spec_of(field: dataclasses.Field) -> Spec | None:
    return field.metadata.get("spec")


def specs(cls) -> dict[str, tuple[dataclasses.Field, Spec]]:
    """The declared settings of table ``cls``, in their order."""
    return {f.name: (f, spec_of(f)) for f in dataclasses.fields(cls) if spec_of(f) is not None}


def unknown_key(where: str, key: str, known, what: str = "") -> str:
    """One line for an unknown key: where it is, the closest known key (dotted as ``where``), and every known key."""
    prefix = where[: len(where) - len(key)] if where.endswith(key) else ""
    hint = did_you_mean(key, known, show=lambda c: repr(prefix + c))
    return f"unknown key {where!r}{what}{hint} (known: {', '.join(known)})"


def convert(key: str, kind: str, v: Any) -> Any:
    """``v`` as a value of ``kind``, or a one-line refusal naming ``key``."""
    if kind == "floats":
        if not isinstance(v, list | tuple) or not all(finite(x) for x in v):
            raise ScenarioError(f"{key} must be a list of numbers, got {v!r}")
        return tuple(float(x) for x in v)
    if kind == "int":
        if isinstance(v, bool) or not isinstance(v, int):
            raise ScenarioError(f"{key} must be an integer, got {v!r}")
        return v
    if kind == "whole":
        if not finite(v) or int(v) != v:
            raise ScenarioError(f"{key} must be a whole number, got {v!r}")
        return int(v)
    if kind == "string":
        if not isinstance(v, str):
            raise ScenarioError(f"{key} must be a string, got {v!r}")
        return v
    if kind == "bool":
        if not isinstance(v, bool):
            raise ScenarioError(f"{key} must be true or false, got {v!r}")
        return v
    if not finite(v):
        raise ScenarioError(f"{key} must be a finite number, got {v!r}")
    return float(v)


def check(key: str, spec: Spec, value: Any) -> None:
    """Refuse ``value`` of setting ``key`` outside its rule: "KEY must be ..., got VALUE"."""
    if spec.rule is not None and not spec.rule.ok(value):
        shown = list(value) if isinstance(value, tuple) else value
        raise ScenarioError(f"{key} must be {spec.rule.says}, got {shown!r}")


def parse_table(cls, table: dict, prefix: str, skip: Sequence[str] = ()):
    """An instance of table ``cls`` from the raw ``table``: unknown keys, wrong types and values outside a rule
    refused in one line; keys in ``skip`` are left to the caller (parsed there)."""
    declared = specs(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(table) - set(names))
    if unknown:
        raise ScenarioError(unknown_key(f"{prefix}.{unknown[0]}", unknown[0], names))
    values = {}
    for k, v in table.items():
        if k in skip:
            continue
        _, spec = declared[k]
        values[k] = convert(f"{prefix}.{k}", spec.kind, v)
    out = cls(**values)
    check_instance(out, prefix)
    return out


def check_instance(obj, prefix: str) -> None:
    """Every declared setting of ``obj`` within its rule (the defaults are: a test holds them)."""
    for name, (_, spec) in specs(type(obj)).items():
        check(f"{prefix}.{name}", spec, getattr(obj, name))
