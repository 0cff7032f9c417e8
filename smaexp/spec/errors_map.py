"""Turn pydantic validation errors into one clear line each: file:line, key path, expectation."""

from __future__ import annotations

import difflib
import typing
from typing import Any, Iterable

import pydantic
from pydantic import BaseModel

from ..errors import SpecError
from .yamlfile import format_path

OVERRIDE_LINE = "--set"


def _resolve_loc(loc: Iterable[Any], data: Any) -> tuple[tuple, bool]:
    """Strip pydantic's union-tag entries from ``loc`` so it is a path in the user's data.

    Returns the path and whether it exists in the data (a missing key's path does not).
    """
    path: list = []
    cur = data
    exists = True
    for part in loc:
        if isinstance(cur, dict) and part in cur:
            path.append(part)
            cur = cur[part]
        elif isinstance(cur, list) and isinstance(part, int) and 0 <= part < len(cur):
            path.append(part)
            cur = cur[part]
        elif isinstance(cur, dict) and isinstance(part, str) and cur.get("kind") == part:
            continue  # discriminator tag inserted by pydantic
        elif isinstance(part, str) and ("[" in part or part.startswith("function-")):
            continue  # function/union wrappers
        else:
            path.append(part)
            exists = False
            cur = None
    return tuple(path), exists


def _model_at(root: type[BaseModel], path: tuple, data: Any) -> type[BaseModel] | None:
    """The pydantic model class that validates the mapping at ``path`` (for "did you mean")."""
    cls: Any = root
    cur = data
    for part in path:
        if isinstance(part, int):
            cur = cur[part] if isinstance(cur, list) and part < len(cur) else None
            cls = _item_type(cls)
        else:
            if not (isinstance(cls, type) and issubclass(cls, BaseModel)) or part not in cls.model_fields:
                return None
            cls = cls.model_fields[part].annotation
            cur = cur.get(part) if isinstance(cur, dict) else None
        cls = _pick(cls, cur)
    return cls if isinstance(cls, type) and issubclass(cls, BaseModel) else None


def _strip(tp: Any) -> Any:
    while typing.get_origin(tp) is typing.Annotated:
        tp = typing.get_args(tp)[0]
    return tp


def _item_type(tp: Any) -> Any:
    tp = _strip(tp)
    args = typing.get_args(tp)
    if typing.get_origin(tp) in (list, tuple) and args:
        return args[0]
    for a in args:  # Optional[list[X]]
        inner = _item_type(a)
        if inner is not None and inner is not a:
            return inner
    return None


def _pick(tp: Any, value: Any) -> Any:
    tp = _strip(tp)
    args = typing.get_args(tp)
    if args and typing.get_origin(tp) in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        models = [_strip(a) for a in args if isinstance(_strip(a), type) and issubclass(_strip(a), BaseModel)]
        kind = value.get("kind") if isinstance(value, dict) else None
        for m in models:
            f = m.model_fields.get("kind")
            if f is not None and kind in typing.get_args(_strip(f.annotation)):
                return m
        if len(models) == 1:
            return models[0]
        if typing.get_origin(tp) is not None:
            for a in args:
                inner = _item_type(a)
                if inner is not None:
                    return _pick(inner, value)
    return tp


def _shown(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return "a list"
    if isinstance(value, str):
        return f"the text {value!r}"
    return repr(value)


def suggest(word: str, options: Iterable[str]) -> str:
    best = difflib.get_close_matches(str(word), [str(o) for o in options], n=1, cutoff=0.6)
    return f" (did you mean '{best[0]}'?)" if best else ""


def describe(err: dict, root: type[BaseModel], data: Any, path: tuple) -> str:
    typ = err["type"]
    ctx = err.get("ctx") or {}
    if typ == "extra_forbidden":
        model = _model_at(root, path[:-1], data)
        allowed = sorted(model.model_fields) if model else []
        hint = suggest(path[-1], allowed)
        if not hint and allowed:
            hint = " (allowed: " + ", ".join(allowed) + ")"
        return f"unknown key{hint}"
    if typ == "missing":
        return "required key is missing"
    if typ == "union_tag_invalid":
        tags = [t.strip().strip("'\"") for t in str(ctx.get("expected_tags", "")).split(",")]
        return f"unknown kind '{ctx.get('tag')}'{suggest(ctx.get('tag'), tags)}; expected one of: " + ", ".join(tags)
    if typ == "union_tag_not_found":
        return "needs a 'kind:' key"
    if typ in ("model_type", "model_attributes_type", "dict_type"):
        return f"expected a mapping of keys, got {_shown(err.get('input'))}"
    if typ == "bool_not_number":
        return f"expected a number, got {_shown(err.get('input'))}"
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    value = err.get("input")
    if typ not in ("model_type", "dict_type") and not isinstance(value, (dict, list)):
        msg = f"{msg} (got {value!r})"
    return msg


def _narrow(err: dict, root: type[BaseModel], data: Any, path: tuple) -> tuple:
    """A section-wide check whose message starts with one of the section's keys ("kp must be
    finite") is about that key: point at it, so the line is the key's own."""
    if err["type"] != "value_error":
        return path
    words = str(err.get("msg", "")).removeprefix("Value error, ").split()
    first = words[0].rstrip(":,") if words else ""
    model = _model_at(root, path, data)
    cur = data
    for p in path:
        cur = cur[p] if isinstance(cur, (dict, list)) else None
    if model is not None and first in model.model_fields and isinstance(cur, dict) and first in cur:
        return path + (first,)
    return path


def spec_errors(exc: pydantic.ValidationError, root: type[BaseModel], data: Any,
                lines: dict, filename: str, overridden: set[tuple] = frozenset(),
                files: dict | None = None) -> SpecError:
    """One :class:`SpecError` per problem. ``files[path]``: the fragment a key came from (see
    :mod:`smaexp.spec.includes`); such a key's problem names that file and its line there."""
    files = files or {}
    problems = []
    seen = set()
    for err in exc.errors(include_url=False):
        path, _ = _resolve_loc(err["loc"], data)
        path = _narrow(err, root, data, path)
        # the line of the deepest part of the path present in the file
        line = None
        where = filename
        if path and any(o[:len(path)] == path or path[:len(o)] == o for o in overridden):
            line = OVERRIDE_LINE
        for n in range(len(path), -1, -1):
            if line is not None:
                break
            if path[:n] in lines:
                line = lines[path[:n]]
                where = files.get(path[:n], filename)
                break
        text = describe(err, root, data, path)
        key = format_path(path)
        if (key, text) in seen:
            continue
        seen.add((key, text))
        if line == OVERRIDE_LINE:
            problems.append(SpecError(text, file=f"{filename} (--set)", key=key))
        else:
            problems.append(SpecError(text, file=where, line=line, key=key))
    return SpecError(problems=problems)
