"""Sweep grids: ``--grid KEY=V1,V2,...`` items, their cartesian product and the seeds.

The grammar is Hydra's ``--multirun key=a,b`` (what users already type), applied to
``--set``'s keys and values:

- ``KEY`` is a ``--set`` key path (``controller.kp``, ``reference.components[0].amplitude``);
- the values are split at commas that stand outside brackets and quotes, and each value is
  read as YAML exactly as ``--set KEY=VALUE`` reads it (``4`` an int, ``4.0`` a float,
  ``null``, ``true``, ``eq29`` a string);
- a value that contains a comma is quoted (``name='a,b'``) or written with ``\\,``
  (``name=a\\,b``); a list or a mapping is written in YAML's flow form, whose commas sit
  inside brackets: ``controller.adapt_range_mm=null,[0.5,16.5]`` has two values, ``null`` and
  ``[0.5, 16.5]`` (quote the whole item for the shell: ``--grid 'KEY=null,[0.5,16.5]'``).

Seeds: ``--seeds N`` runs every point with the spec's seed ``s`` and ``s+1 .. s+N-1``, so that
``--seeds 1`` (the default) is the spec's own run; ``--grid seed=1,5,9`` names seeds instead.
Pure functions: no files, no spec loading (:mod:`smaexp.sweep.plan` does that).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any, Sequence

import yaml

from ..errors import UsageError
from ..spec.overrides import parse_key_path
from ..spec.yamlfile import format_path

_OPEN = {"[": "]", "{": "}"}


def split_values(text: str) -> list[str]:
    """``"4,8,[0.5,16.5],'a,b'"`` -> ``["4", "8", "[0.5,16.5]", "'a,b'"]``: split at commas
    outside brackets and quotes; ``\\,`` is a literal comma. Raises ``ValueError`` on an
    unbalanced bracket or quote, or an empty value."""
    out: list[str] = []
    cur: list[str] = []
    stack: list[str] = []
    quote: str | None = None
    i = 0
    while i < len(text):
        c = text[i]
        if quote:
            cur.append(c)
            if c == quote:
                quote = None
        elif c == "\\" and i + 1 < len(text) and text[i + 1] == ",":
            cur.append(",")
            i += 1
        elif c in "'\"":
            quote = c
            cur.append(c)
        elif c in _OPEN:
            stack.append(_OPEN[c])
            cur.append(c)
        elif c in "]}":
            if not stack or stack.pop() != c:
                raise ValueError(f"unbalanced '{c}'")
            cur.append(c)
        elif c == "," and not stack:
            out.append("".join(cur))
            cur = []
        else:
            cur.append(c)
        i += 1
    if quote:
        raise ValueError(f"unclosed quote {quote}")
    if stack:
        raise ValueError("unclosed '" + ("[" if stack[-1] == "]" else "{") + "'")
    out.append("".join(cur))
    if any(not v.strip() for v in out):
        raise ValueError("empty value (two commas in a row, or a comma at an end)")
    return [v.strip() for v in out]


def parse_value(text: str) -> Any:
    """A value as ``--set`` reads it (YAML; text that is not YAML stays text)."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


@dataclass(frozen=True)
class Axis:
    """One ``--grid`` item: ``key`` (as typed), its parsed ``path``, the value texts as typed
    and their parsed values."""

    item: str
    key: str
    path: tuple
    texts: tuple[str, ...]
    values: tuple[Any, ...]

    @property
    def name(self) -> str:
        """The table's column name: the key path, normalised (``a.b[0].c``)."""
        return format_path(self.path)

    def override(self, i: int) -> str:
        return f"{self.key}={self.texts[i]}"


def parse_axis(item: str) -> Axis:
    """Parse one ``--grid KEY=V1,V2,...`` item; errors name the item."""
    if "=" not in item:
        raise UsageError("expected KEY=V1,V2,... (e.g. controller.kp=4,8,16)", key=f"--grid {item}")
    key, rest = item.split("=", 1)
    try:
        path = parse_key_path(key)
    except UsageError:
        raise UsageError(f"bad key path '{key.strip()}' (use e.g. controller.kp or "
                         f"reference.components[0].amplitude)", key=f"--grid {item}") from None
    try:
        texts = split_values(rest)
    except ValueError as exc:
        raise UsageError(f"{exc}; values are V1,V2,... (a list is [a,b], a comma inside a value "
                         f"is quoted or written \\,)", key=f"--grid {item}") from None
    if len(set(texts)) != len(texts):
        dup = next(t for t in texts if texts.count(t) > 1)
        raise UsageError(f"value {dup} is given twice", key=f"--grid {item}")
    return Axis(item=item, key=key.strip(), path=path, texts=tuple(texts),
                values=tuple(parse_value(t) for t in texts))


@dataclass(frozen=True)
class GridPoint:
    """One point of a sweep: its values (one per axis, as indices into the axes' values), its
    seed, and the ``--set`` overrides that make it (fixed ``--set`` items first)."""

    index: int
    choice: tuple[int, ...]
    seed: int | None  # None: the spec's own seed (or a ``seed`` axis)
    overrides: tuple[str, ...]
    label: str = ""   # the point's own overrides and seed, for progress lines


def parse_grid(items: Sequence[str], fixed: Sequence[str] = ()) -> list[Axis]:
    """Parse every ``--grid`` item; a key given twice (or also in ``--set``) is an error."""
    axes = [parse_axis(it) for it in items]
    seen: dict[tuple, str] = {}
    for f in fixed:
        if "=" in f:
            try:
                path = parse_key_path(f.split("=", 1)[0])
            except UsageError as exc:
                raise UsageError(exc.message, key=f"--set {f}") from None
            seen.setdefault(path, f"--set {f}")
    for a in axes:
        if a.path in seen:
            raise UsageError(f"{a.name} is also given by {seen[a.path]}", key=f"--grid {a.item}")
        seen[a.path] = f"--grid {a.item}"
    return axes


def expand(axes: Sequence[Axis], seeds: Sequence[int] | None, fixed: Sequence[str] = ()) -> list[GridPoint]:
    """The cartesian product of the axes (the first axis varies slowest) times the seeds (the
    innermost loop). ``seeds`` None: the axes say the seed (``--grid seed=...``) or the spec's
    own seed applies."""
    points: list[GridPoint] = []
    for choice in itertools.product(*(range(len(a.texts)) for a in axes)):
        own = [a.override(i) for a, i in zip(axes, choice)]
        for s in (seeds if seeds is not None else [None]):
            extra = [f"seed={s}"] if s is not None else []
            points.append(GridPoint(index=len(points), choice=tuple(choice), seed=s,
                                    overrides=tuple(list(fixed) + own + extra),
                                    label=" ".join(own + extra)))
    return points


def seed_list(base_seed: int, n: int) -> list[int]:
    """``--seeds N``: the spec's seed and the next ``N - 1``."""
    if n < 1:
        raise UsageError(f"expected at least 1 seed, got {n}", key="--seeds")
    return [base_seed + i for i in range(n)]
