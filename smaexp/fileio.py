"""Safe file writes: temporary file, fsync, rename; never a half-written file that looks whole."""

from __future__ import annotations

import errno
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Callable


#: what a lab user is told for the system's errors that a run's files meet most (a full disk
#: first); the system's own text follows in brackets
_OS_REASONS = {errno.ENOSPC: "the disk is full", errno.EDQUOT: "the disk quota is used up",
               errno.EROFS: "the file system is read-only", errno.EIO: "the disk failed to read or write"}


def os_reason(exc: OSError) -> str:
    """One readable line for an OSError from writing or reading files: ``the disk is full (No
    space left on device)`` for ENOSPC, whoever raised it (pyarrow's own text, "Error writing
    bytes to file. Detail: [errno 28] ...", is replaced by the system's); else the system's
    text for its errno, else the error's own."""
    code = getattr(exc, "errno", None)
    text = os.strerror(code) if isinstance(code, int) and code > 0 else (exc.strerror or str(exc))
    what = _OS_REASONS.get(code)
    return f"{what} ({text})" if what else text


def _file_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


_MODE = _file_mode()


def atomic_write(path: str | os.PathLike, write: Callable[[str], None], *, sync: bool = True) -> Path:
    """Write ``path`` through ``write(tmp_path)`` and rename it into place atomically.

    The temporary file lives in the same folder (so the rename is atomic on POSIX), is fsynced
    before the rename (and the folder after it) unless ``sync`` is False, and is removed if
    ``write`` fails. Without ``sync`` a killed process still leaves either the old file or the
    whole new one; only a crash of the machine may leave the new name on an incomplete file.
    """
    staged = StagedFile(path, sync=sync)
    try:
        write(staged.tmp)
        staged.commit()
    except BaseException:
        staged.discard()
        raise
    return staged.path


class StagedFile:
    """A file written under a hidden temporary name beside ``path`` (``.NAME.*.tmp``), for as
    long as the writer likes, then renamed into place by :meth:`commit` (fsynced first, and the
    folder after, with ``sync``) or removed by :meth:`discard`: what :func:`atomic_write` does
    for a file written in one call, for one written over time (a dataset's part, block by
    block). Until the commit nothing at ``path`` changes."""

    def __init__(self, path: str | os.PathLike, *, sync: bool = True):
        self.path = Path(path)
        self.sync = sync
        fd, self.tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=self.path.parent)
        os.close(fd)

    def commit(self) -> Path:
        os.chmod(self.tmp, _MODE)  # mkstemp makes 0600; a dataset is as readable as any file
        if self.sync:
            with open(self.tmp, "rb+") as f:
                os.fsync(f.fileno())
        os.replace(self.tmp, self.path)
        if self.sync:
            fsync_dir(self.path.parent)  # (its errors are ignored: the file is in place)
        return self.path

    def discard(self) -> None:
        try:
            os.unlink(self.tmp)
        except FileNotFoundError:
            pass


def atomic_write_text(path: str | os.PathLike, text: str, *, sync: bool = True) -> Path:
    def _write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
    return atomic_write(path, _write, sync=sync)


def atomic_write_json(path: str | os.PathLike, data: Any, *, sync: bool = True) -> Path:
    return atomic_write_text(path, json.dumps(data, indent=2, sort_keys=False, default=_json_default) + "\n",
                             sync=sync)


def _json_default(obj: Any) -> Any:
    import numpy as np
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


def fsync_dir(folder: Path) -> None:
    """fsync a folder (a rename in it is then on disk); errors are ignored."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def finite_json(obj: Any) -> Any:
    """``obj`` as strict-JSON data, recursively: non-finite floats (NaN, infinities) become None,
    numpy scalars their Python values, tuples lists (what ``json.dumps(..., allow_nan=False)``
    then writes without complaint)."""
    if hasattr(obj, "dtype") and hasattr(obj, "item") and not hasattr(obj, "__len__"):
        obj = obj.item()                      # a numpy scalar: its Python value
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_json(v) for v in obj]
    return obj
