"""Copies of a few columns of every row a data sink writes, for the metrics at the run's close
(:attr:`smaexp.store.dataset.ParquetSink.kept`), so that they need not read the file back.

The rows go into one float64 array per column, reserved at the first block for as many rows as
``max_bytes`` allows: the reservation is address space only (the pages are touched as rows
arrive, by the thread that writes them), so a short run's costs what it holds. Reading them at
the close is a view. Measured on this machine before: a list of each block's copies joined at
the close cost a 601 s run's close 8.7-10.4 ms (four columns, 19 MB of pages touched for the
first time, in the close, on the run's critical path).
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np


class KeptColumns:
    """The columns ``names`` of every row added, while they fit in ``max_bytes`` (float64);
    once they outgrow it they are dropped for good (:attr:`dropped`)."""

    def __init__(self, names: Sequence[str], max_bytes: int):
        self.names = list(names)
        self.max_rows = int(max_bytes) // (8 * max(len(self.names), 1))
        self.rows = 0
        self.dropped = False
        self._store: np.ndarray | None = None  # (columns, max_rows), reserved at the first add

    def add(self, cols: Mapping[str, np.ndarray]) -> None:
        """The block's rows of each kept column (copied: the block is not ours)."""
        if self.dropped:
            return
        n = len(cols[self.names[0]])
        end = self.rows + n
        if end > self.max_rows:  # too long a run: the metrics read the file a row group at a time
            self.dropped, self._store = True, None
            return
        if self._store is None:
            self._store = np.empty((len(self.names), self.max_rows))
        for i, name in enumerate(self.names):
            self._store[i, self.rows:end] = cols[name]
        self.rows = end

    def columns(self) -> dict[str, np.ndarray] | None:
        """Every kept column as a view of the rows added (None once dropped)."""
        if self.dropped:
            return None
        if self._store is None:
            return {name: np.empty(0) for name in self.names}
        return {name: self._store[i, :self.rows] for i, name in enumerate(self.names)}
