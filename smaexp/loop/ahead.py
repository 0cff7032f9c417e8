"""Work for the next block done on a helper thread while this block's steps are taken.

The compiled loop runs a block of steps without the GIL; the Python around it (the next
block's reference values, the sensors' next normal deviates) is pure numpy, which also runs
without the GIL on arrays this long. :func:`submit` hands such work to one helper thread, so
it is done on the second core while the first takes the steps: the same calls in the same
order, only earlier, so every value is the same. Used by :func:`smaexp.loop.runner.run_loop`
(the reference) and :class:`smaexp.compiled.executor.CompiledSteps` (the deviates).
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import Future, ThreadPoolExecutor

_lock = threading.Lock()
_pool: tuple[int, ThreadPoolExecutor] | None = None


def submit(fn, *args) -> Future:
    """``fn(*args)`` on the helper thread (one per process: a forked child, such as a sweep
    worker, makes its own, as the parent's thread does not exist there)."""
    global _pool
    pid = os.getpid()
    with _lock:
        if _pool is None or _pool[0] != pid:
            _pool = (pid, ThreadPoolExecutor(max_workers=1, thread_name_prefix="smaexp-ahead"))
        pool = _pool[1]
    return pool.submit(fn, *args)
