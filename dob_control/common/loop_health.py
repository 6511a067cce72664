"""
Loop-health statistics shared by the controller and the emulator, without ROS.

Two kinds of figure, both in microseconds (docs/reference.md §5.4, §7):

- `Window`: the last ``size`` samples of a time (callback time, measurement-to-command
  latency, compute time), summarised as p50 / p99 / p99.9 / max by ``numpy.percentile``
  (linear interpolation, one call for the three). Appending is O(1) and thread-safe enough
  for one writer (a ``deque``).
- `Histogram`: every sample of a whole run in fixed bins (period lateness of the emulator's
  real-time loop), so that a percentile over hours costs no memory; a percentile is the upper
  edge of the bin where the cumulative count first reaches it, and the exact largest sample
  is kept apart.

Both are written by the hot path and read by the diagnostics timer; a reader takes a copy
(`Window.copy`, `Histogram.copy`) and summarises it outside any lock.
"""
from __future__ import annotations

from collections import deque

import numpy as np


SUMMARY_PERCENTILES = (50.0, 99.0, 99.9)
SUMMARY_KEYS = ('p50', 'p99', 'p99.9', 'max')


def key_suffix(q: str) -> str:
    """Return summary key `q` as it goes into a /diagnostics key (``'p99.9'``: ``'p99_9'``)."""
    return q.replace('.', '_')


class Window:
    """The last `size` samples of a time, in us."""

    def __init__(self, size: int = 5000):
        self._d: deque = deque(maxlen=size)

    def add(self, us: float) -> None:
        self._d.append(us)

    def __len__(self) -> int:
        return len(self._d)

    def values(self) -> np.ndarray:
        """Return a copy of the samples (oldest first)."""
        return np.array(self._d, float)

    def copy(self) -> 'Window':
        """Return a copy to summarise outside the writer's lock (as `Histogram.copy`)."""
        w = Window(self._d.maxlen)
        w._d.extend(self._d)
        return w

    def summary(self, empty: float | None = 0.0) -> dict:
        """
        ``{'p50', 'p99', 'p99.9', 'max'}`` of the window.

        An empty window gives `empty` for each (None: an empty dict).
        """
        a = self.values()
        if not a.size:
            return {} if empty is None else dict.fromkeys(SUMMARY_KEYS, empty)
        p50, p99, p999 = np.percentile(a, SUMMARY_PERCENTILES)
        return {'p50': float(p50), 'p99': float(p99), 'p99.9': float(p999),
                'max': float(a.max())}


class Histogram:
    """Every sample of a run in `bins` bins of `bin_us`; the last bin holds all later ones."""

    def __init__(self, bin_us: float = 10.0, bins: int = 5001):
        self.bin_us = bin_us
        self.counts = np.zeros(bins, np.int64)
        self.max_us = 0.0

    def add(self, us: float) -> None:
        self.counts[min(int(us // self.bin_us), self.counts.size - 1)] += 1
        if us > self.max_us:
            self.max_us = us

    @property
    def total(self) -> int:
        return int(self.counts.sum())

    def copy(self) -> 'Histogram':
        h = Histogram(self.bin_us, self.counts.size)
        h.counts = self.counts.copy()
        h.max_us = self.max_us
        return h

    def percentile(self, q: float) -> float | None:
        """Upper edge (us) of the bin where the share `q` percent is reached (None if empty)."""
        n = self.total
        if not n:
            return None
        c = np.cumsum(self.counts) / n
        return float((np.searchsorted(c, q / 100) + 1) * self.bin_us)


__all__ = ['Window', 'Histogram', 'key_suffix', 'SUMMARY_PERCENTILES', 'SUMMARY_KEYS']
