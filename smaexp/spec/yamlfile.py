"""YAML with line numbers: load a spec file into plain data plus a map key path -> line.

PyYAML's node tree carries marks; walking it gives every key's line so that validation errors
can name ``file:line``. Duplicate keys (which YAML loaders silently overwrite) are errors here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from ..errors import SmaexpError, SpecError

Path_ = tuple  # a key path: tuple of str (mapping keys) and int (list indices)


class _Loader(yaml.SafeLoader):
    pass


def parse_yaml(text: str, filename: str) -> tuple[Any, dict[Path_, int]]:
    """Return ``(data, lines)``; ``lines[path]`` is the 1-based line of that key or item."""
    try:
        loader = _Loader(text)
        try:
            node = loader.get_single_node()
            if node is None:
                return None, {}
            problems: list[SmaexpError] = []
            lines: dict[Path_, int] = {(): node.start_mark.line + 1}
            _walk(node, (), lines, problems, filename)
            if problems:
                raise SpecError(problems=problems)
            data = loader.construct_document(node)
        finally:
            loader.dispose()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark else None
        col = f", column {mark.column + 1}" if mark else ""
        what = exc.problem or exc.context or "YAML syntax error"
        raise SpecError(f"YAML syntax error{col}: {what}", file=filename, line=line) from None
    except yaml.YAMLError as exc:
        raise SpecError(f"YAML error: {exc}", file=filename) from None
    return data, lines


def _walk(node: yaml.Node, path: Path_, lines: dict, problems: list, filename: str) -> None:
    if isinstance(node, yaml.MappingNode):
        seen: dict[Any, int] = {}
        for key_node, value_node in node.value:
            key = key_node.value
            line = key_node.start_mark.line + 1
            if key in seen:
                problems.append(SpecError(f"duplicate key (first given on line {seen[key]})",
                                          file=filename, line=line, key=format_path(path + (key,))))
                continue
            seen[key] = line
            lines[path + (key,)] = line
            _walk(value_node, path + (key,), lines, problems, filename)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            lines[path + (i,)] = item.start_mark.line + 1
            _walk(item, path + (i,), lines, problems, filename)


def format_path(path: Path_) -> str:
    out = ""
    for p in path:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += ("." if out else "") + str(p)
    return out or "(top level)"


def read_spec_text(path: str | Path) -> str:
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SpecError("spec file not found", file=str(p)) from None
    except IsADirectoryError:
        raise SpecError("is a folder, expected a spec file (.yaml)", file=str(p)) from None
    except UnicodeDecodeError:
        raise SpecError("not a text file (expected UTF-8 YAML)", file=str(p)) from None
    except OSError as exc:
        raise SpecError(f"cannot read spec file ({exc.strerror})", file=str(p)) from None
