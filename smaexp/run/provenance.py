"""What a run records about where it came from: code version, packages, machine."""

from __future__ import annotations

import hashlib
import os
import platform
import socket
import subprocess
import sys
from functools import lru_cache
from importlib import metadata
from pathlib import Path

PACKAGES = ("smaexp", "numpy", "pandas", "pyarrow", "pydantic", "numba", "scipy", "rerun-sdk", "typer")


FILE_KEYS = ("file", "model_file")


def referenced_files(loaded) -> dict[str, str]:
    """``{path as written: sha256}`` of every file a spec names (``file:``, ``model_file:``
    keys at any depth; relative to the spec's folder). Missing files are left out (the build
    has already said so)."""
    out: dict[str, str] = {}

    def walk(node):
        if isinstance(node, dict):
            for k, v in node.items():
                if k in FILE_KEYS and isinstance(v, str):
                    p = loaded.resolve(v)
                    if p.is_file():
                        out[v] = "sha256:" + hashlib.sha256(p.read_bytes()).hexdigest()
                else:
                    walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(loaded.spec.model_dump(mode="json"))
    return out


def spec_hash(loaded, inputs: dict[str, str] | None = None) -> str:
    """sha256 of what decides a run: the resolved spec (defaults filled, overrides applied; not
    where the spec file lies) and the contents of the files it names (model files, tables).
    Two runs with the same hash and seed ran the same experiment (with the same code version,
    which ``git`` in the meta records separately). ``inputs``: :func:`referenced_files`, if
    already computed."""
    h = hashlib.sha256(loaded.resolved_body().encode("utf-8"))
    for name, digest in sorted((referenced_files(loaded) if inputs is None else inputs).items()):
        h.update(f"\n{name}={digest}".encode("utf-8"))
    return "sha256:" + h.hexdigest()


@lru_cache(maxsize=1)
def git_state() -> dict:
    """Commit and dirty flag of the smaexp source tree, if it is a git checkout."""
    src = Path(__file__).resolve().parents[2]
    try:
        commit = subprocess.run(["git", "-C", str(src), "rev-parse", "HEAD"], capture_output=True,
                                text=True, timeout=5)
        if commit.returncode != 0:
            return {"commit": None, "dirty": None}
        dirty = subprocess.run(["git", "-C", str(src), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5)
        return {"commit": commit.stdout.strip(), "dirty": bool(dirty.stdout.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


@lru_cache(maxsize=1)
def package_versions() -> dict:
    out = {}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def environment() -> dict:
    return {
        "python": sys.version.split()[0],
        "implementation": platform.python_implementation(),
        "platform": platform.platform(),
        "host": socket.gethostname(),
        "cpu_count": os.cpu_count(),
        "packages": package_versions(),
        "git": git_state(),
    }
