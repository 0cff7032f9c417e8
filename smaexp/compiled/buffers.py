"""Row buffers handed over to the sinks and taken back once nothing holds them.

The compiled executor hands each block's rows to the sinks as views of one buffer and starts
the next block in another (:meth:`smaexp.compiled.executor.CompiledSteps.take`). A new buffer
for every block is memory the kernel touches for the first time: a page fault per 4 KiB, taken
inside the block by the loop's own thread. Measured on the PI sine (601 s, blocks of 16384
rows, 24 x 16385 float64 a buffer, ``getrusage`` minor faults and the block calls' thread CPU
time): 11 600 more faults in the run than with the rows dropped unwritten, and each block call
6.1-6.3 ms of CPU against 4.3-4.6 ms (the writer thread keeps a part's worth of blocks alive,
200 000 rows, so the allocator cannot hand the same memory back); taken back, 4.4-4.8 ms. As
many buffers are alive at once as before (some 20 in a long run), so the peak memory is the
same; they are let go with the executor.

:class:`Recycler` keeps the buffers it made and gives one back once no view of it is left
anywhere: a numpy view holds a reference to the array it views (``base``), and so does
whatever holds the view (an Arrow buffer over it holds the view), so a buffer whose only
references are the recycler's own is free. Its contents are then overwritten by the next
block; nothing can read them any more.
"""

from __future__ import annotations

import sys

import numpy as np

#: references to a kept buffer when nothing else holds it: the recycler's list and
#: ``sys.getrefcount``'s own argument
_FREE_REFS = 2


class Recycler:
    """Float64 buffers of one shape, made on demand and given back when free (module
    docstring); at most ``keep`` are kept (beyond them a new buffer is made and dropped as
    before). The shape changes only with :meth:`resize` (the kept ones are then dropped)."""

    def __init__(self, shape: tuple[int, ...], keep: int = 32):
        self.shape = tuple(shape)
        self.keep = keep
        self._kept: list[np.ndarray] = []
        self.made = 0  # buffers made (for the tests and benchmarks)

    def get(self) -> np.ndarray:
        """A buffer of :attr:`shape` that nothing else references (contents undefined)."""
        kept = self._kept
        for i in range(len(kept)):
            if sys.getrefcount(kept[i]) == _FREE_REFS:
                return kept[i]
        buf = np.empty(self.shape)
        self.made += 1
        if len(kept) < self.keep:
            kept.append(buf)
        return buf

    def resize(self, shape: tuple[int, ...]) -> None:
        """Buffers of ``shape`` from now on (those kept are let go: their holders keep theirs)."""
        self.shape = tuple(shape)
        self._kept = []
