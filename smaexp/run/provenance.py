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


def spec_hash(resolved_yaml: str) -> str:
    """sha256 of the resolved spec text (after overrides and defaults)."""
    return "sha256:" + hashlib.sha256(resolved_yaml.encode("utf-8")).hexdigest()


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
