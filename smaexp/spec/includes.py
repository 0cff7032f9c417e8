"""Spec includes and the paths a spec names.

Any mapping of a spec (a section such as ``plant:``, a nested one, or the spec itself) may say
``include: FILE``: FILE is a YAML mapping (a *fragment*) whose keys are merged under the
mapping's own, which win (a deep merge: mappings merge key by key, lists and values are
replaced)::

    plant:
      include: ../thesis-rig/rig.yaml      # {kind: simulated_wire, wire: {...}, ...}
      load_g: 400                          # overrides the fragment's load_g

FILE is relative to the file that names it (a spec, or a fragment: fragments may include
fragments; a cycle is an error). A key that came from a fragment keeps its origin, so a problem
with it names the fragment's file and line. What is validated, stored (``spec.yaml`` of the run)
and hashed is the merged content; the fragments are listed in ``meta.json``'s ``inputs``.

Paths. A key naming a file (``file``, or a name ending in ``_file``, e.g. ``model_file``) holds
a path relative to the file it is written in. To keep one rule for everything downstream, the
loader rewrites every such relative path to be relative to the *spec's* folder: paths from a
fragment are rebased from the fragment's folder, and paths given with ``--set`` from the current
folder (where the user stands). ``LoadedSpec.resolve`` then resolves them all the same way.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from ..errors import SpecError
from .yamlfile import format_path, parse_yaml

INCLUDE = "include"

__all__ = ["INCLUDE", "is_file_key", "resolve_includes", "rebase_value", "Origins"]


def is_file_key(key: Any) -> bool:
    """Whether a spec key names a file (its value is a path): ``file``, ``*_file``, ``include``."""
    return isinstance(key, str) and (key in ("file", INCLUDE) or key.endswith("_file"))


def _rebase(value: str, from_dir: Path, to_dir: Path) -> str:
    p = Path(value).expanduser()
    if p.is_absolute() or value.startswith("~"):
        return value
    return os.path.relpath(os.path.abspath(from_dir / p), os.path.abspath(to_dir))


def rebase_value(value: Any, from_dir: Path, to_dir: Path) -> Any:
    """``value`` (a ``--set`` value: a path, or a mapping/list holding file keys) with every
    relative path of a file key rebased from ``from_dir`` to ``to_dir``."""
    if isinstance(value, dict):
        return {k: (_rebase(v, from_dir, to_dir) if is_file_key(k) and isinstance(v, str)
                    else rebase_value(v, from_dir, to_dir)) for k, v in value.items()}
    if isinstance(value, list):
        return [rebase_value(v, from_dir, to_dir) for v in value]
    return value


class Origins:
    """Where each key of the merged spec was written: ``lines[path]`` (1-based line) and
    ``files[path]`` (the fragment's file name; absent for the spec's own keys)."""

    def __init__(self, lines: dict, filename: str):
        self.lines = dict(lines)
        self.files: dict[tuple, str] = {}
        self.filename = filename
        #: every fragment file read, in order (absolute paths)
        self.fragments: list[Path] = []

    def file_of(self, path: tuple) -> str:
        for n in range(len(path), -1, -1):
            if path[:n] in self.lines:
                return self.files.get(path[:n], self.filename)
        return self.filename

    def line_of(self, path: tuple) -> int | None:
        for n in range(len(path), -1, -1):
            if path[:n] in self.lines:
                return self.lines[path[:n]]
        return None

    def error(self, message: str, path: tuple) -> SpecError:
        return SpecError(message, file=self.file_of(path), line=self.line_of(path), key=format_path(path))


def resolve_includes(data: Any, origins: Origins, spec_dir: Path, *, cwd: Path | None = None) -> Any:
    """Merge every ``include:`` of ``data`` (in place where it can; returns the new root).

    ``spec_dir``: the folder relative paths end up relative to (the spec's). An ``include``
    written in the spec is relative to ``spec_dir``; one written in a fragment, to the
    fragment's folder. Raises :class:`~smaexp.errors.SpecError` naming file, line and key.
    """
    return _walk(data, (), origins, Path(spec_dir), [])


def _dir_of(path: tuple, origins: Origins, spec_dir: Path) -> Path:
    f = origins.files.get(path)
    return Path(f).parent if f else spec_dir


def _walk(node: Any, path: tuple, origins: Origins, spec_dir: Path, stack: list[Path]) -> Any:
    if isinstance(node, dict):
        if INCLUDE in node:
            node = _include(node, path, origins, spec_dir, stack)
        for k in list(node):
            node[k] = _walk(node[k], path + (k,), origins, spec_dir, stack)
    elif isinstance(node, list):
        for i in range(len(node)):
            node[i] = _walk(node[i], path + (i,), origins, spec_dir, stack)
    return node


def _include(node: dict, path: tuple, origins: Origins, spec_dir: Path, stack: list[Path]) -> dict:
    key = path + (INCLUDE,)
    value = node[INCLUDE]
    if not isinstance(value, str) or not value.strip():
        raise origins.error(f"include: expected the path of a YAML file (a mapping), got {value!r}", key)
    # where the include key was written: relative paths in the spec were rebased to spec_dir
    written_in = origins.files.get(key)
    base = Path(written_in).parent if written_in else spec_dir
    file = Path(value).expanduser()
    file = file if file.is_absolute() else base / file
    real = Path(os.path.abspath(file))
    chain = stack + [real]
    if real in stack:
        names = " -> ".join(str(p) for p in chain[stack.index(real):])
        raise origins.error(f"include cycle: {names}", key)
    try:
        text = file.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise origins.error(f"include: file not found: {file}", key) from None
    except IsADirectoryError:
        raise origins.error(f"include: {file} is a folder, expected a YAML file", key) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise origins.error(f"include: cannot read {file} ({getattr(exc, 'strerror', None) or exc})", key) from None
    fname = str(file)
    frag, frag_lines = parse_yaml(text, fname)
    if frag is None:
        frag = {}
    if not isinstance(frag, dict):
        raise SpecError(f"an included file is a mapping of keys, got {type(frag).__name__} "
                        f"(included at {origins.file_of(key)}:{origins.line_of(key)} {format_path(key)})",
                        file=fname, line=1)
    # the fragment's own keys, mounted at `path`, remembered as written in the fragment
    sub = Origins(frag_lines, fname)
    frag = _walk(frag, (), sub, file.parent, chain)
    origins.fragments.append(real)
    origins.fragments.extend(f for f in sub.fragments if f not in origins.fragments)
    _rebase_paths(frag, file.parent, spec_dir)
    own = {k: v for k, v in node.items() if k != INCLUDE}
    for p, line in sub.lines.items():
        mounted = path + p
        if not _present(own, p):  # a key the spec gives beside the include keeps the spec's line
            origins.lines[mounted] = line
            origins.files[mounted] = sub.files.get(p, fname)
    origins.lines.pop(key, None)
    origins.files.pop(key, None)
    return _merge(frag, own)


def _present(own: dict, p: tuple) -> bool:
    cur: Any = own
    for part in p:
        if isinstance(cur, dict) and part in cur:
            cur = cur[part]
        else:
            return False
    return True


def _rebase_paths(node: Any, frag_dir: Path, spec_dir: Path) -> None:
    """Every file key of a merged fragment (its own and those of fragments it included, which
    are relative to its folder by now) goes from the fragment's folder to the spec's."""
    if isinstance(node, dict):
        for k, v in node.items():
            if is_file_key(k) and isinstance(v, str):
                node[k] = _rebase(v, frag_dir, spec_dir)
            else:
                _rebase_paths(v, frag_dir, spec_dir)
    elif isinstance(node, list):
        for v in node:
            _rebase_paths(v, frag_dir, spec_dir)


def _merge(base: dict, over: dict) -> dict:
    """``over`` merged onto ``base``: mappings key by key, anything else replaced."""
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out
