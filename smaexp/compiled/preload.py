"""Importing this module loads the compiled loop from numba's cache into the process, if the
cache holds it (never compiles: a cold cache is the warm-up's, :mod:`smaexp.compiled.warmup`).

The sweep's forkserver imports it (:data:`smaexp.sweep.pool.PRELOAD`), so every worker it forks
starts with the loop loaded: a worker's first compiled point took 0.78 s of wall time (0.88 s
of CPU) loading it, the next ones 0.03 s; loaded once in the server (0.47 s), each worker's
first point takes 0.05 s. Any failure here is left for the workers to meet on their own: a
forkserver that cannot import a preloaded module must still serve.
"""

from __future__ import annotations


def _load() -> bool:
    try:
        from .warmup import cache_ready, compile_loop
        if not cache_ready():
            return False
        compile_loop()  # a few steps of each controller kind: with a warm cache it only loads
        return True
    except Exception:  # noqa: BLE001 - see the module docstring
        return False


LOADED = _load()
