"""``--set key.path=value`` overrides applied to the raw spec data before validation.

A path given with ``--set`` (the value of a file key such as ``controller.model_file`` or
``plant.include``, or such keys inside a mapping value) is relative to the current folder, where
the user stands; ``apply_overrides(..., rebase=(cwd, spec_dir))`` rewrites it relative to the
spec's folder, where the spec's own paths are relative to (see :mod:`smaexp.spec.includes`).
"""

from __future__ import annotations

import re
from typing import Any

import yaml

from ..errors import UsageError

_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def parse_key_path(text: str) -> tuple:
    path: list = []
    pos = 0
    text = text.strip()
    while pos < len(text):
        if text[pos] == ".":
            pos += 1
            continue
        m = _TOKEN.match(text, pos)
        if not m:
            raise UsageError(f"bad key path '{text}' (use e.g. plant.load_g or reference.components[0].amplitude)",
                             key="--set")
        path.append(m.group(1) if m.group(1) is not None else int(m.group(2)))
        pos = m.end()
    if not path:
        raise UsageError("empty key path", key="--set")
    return tuple(path)


def parse_override(item: str) -> tuple[tuple, Any]:
    """``"a.b[0].c=1.5"`` -> ``(("a", "b", 0, "c"), 1.5)``; the value is read as YAML."""
    if "=" not in item:
        raise UsageError(f"'{item}' is not key.path=value", key="--set")
    key, value = item.split("=", 1)
    try:
        parsed = yaml.safe_load(value) if value.strip() else None
    except yaml.YAMLError:
        parsed = value
    return parse_key_path(key), parsed


def apply_overrides(data: dict, items: list[str], rebase: tuple | None = None) -> set[tuple]:
    """Apply ``items`` in order to ``data`` (in place); return the set of paths touched.

    ``rebase=(from_dir, to_dir)``: relative paths of file keys in the values are rewritten from
    ``from_dir`` (the current folder) to ``to_dir`` (the spec's folder)."""
    from .includes import is_file_key, rebase_value

    touched: set[tuple] = set()
    for item in items:
        path, value = parse_override(item)
        if rebase is not None:
            if is_file_key(path[-1]) and isinstance(value, str):
                value = rebase_value({path[-1]: value}, *rebase)[path[-1]]
            else:
                value = rebase_value(value, *rebase)
        cur: Any = data
        for i, part in enumerate(path[:-1]):
            nxt = path[i + 1]
            if isinstance(part, int):
                if not isinstance(cur, list) or part >= len(cur):
                    raise UsageError(f"'{item}': index [{part}] is out of range", key="--set")
                cur = cur[part]
            else:
                if not isinstance(cur, dict):
                    raise UsageError(f"'{item}': '{part}' is inside a value that is not a mapping", key="--set")
                if part not in cur or cur[part] is None:
                    cur[part] = [] if isinstance(nxt, int) else {}
                cur = cur[part]
        last = path[-1]
        if isinstance(last, int):
            if not isinstance(cur, list) or last > len(cur):
                raise UsageError(f"'{item}': index [{last}] is out of range", key="--set")
            if last == len(cur):
                cur.append(value)
            else:
                cur[last] = value
        else:
            if not isinstance(cur, dict):
                raise UsageError(f"'{item}': the parent of '{last}' is not a mapping", key="--set")
            cur[last] = value
        touched.add(path)
    return touched


def rebase_item(item: str, from_dir, to_dir) -> str:
    """An override ``key=value`` whose file paths were written relative to ``from_dir`` (e.g. in
    a suite file's ``set:``), rewritten relative to ``to_dir`` (unchanged if it names no path)."""
    from .includes import is_file_key, rebase_value

    path, value = parse_override(item)
    new = rebase_value({path[-1]: value} if is_file_key(path[-1]) else value, from_dir, to_dir)
    if is_file_key(path[-1]):
        new = new[path[-1]]
    if new == value:
        return item
    text = new if isinstance(new, str) else yaml.safe_dump(new, default_flow_style=True).strip()
    return f"{item.split('=', 1)[0]}={text}"
