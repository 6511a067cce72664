"""
Reference velocities that take effect at their header stamp (ROS-free).

The timing contract of `/dob_controller/reference_velocity` (TwistStamped ``Vr``):

- a message takes effect at its header stamp: the controller keeps pending references and, at
  each measurement with stamp ``t``, applies the newest one whose stamp is ``<= t``;
- stamp 0 means "now": it takes effect at the next measurement the controller answers;
- a reference stamped before the one already in effect is stale and dropped (counted).

An experiment node that knows its plan publishes every reference ahead of time with the sim
time it is meant for, so a lockstep run does not depend on when messages arrive: the same
inputs give the same log, bit for bit.

A stream that stops is a stopped input (`at` with ``timeout_ns > 0``): a message is fresh
from the robot time it was received (the newest measurement stamp then) or, if later, its own
stamp; once the newest message is older than ``timeout_ns``, ``Vr`` ramps linearly to zero
over ``ramp_ns`` and stays there until the next message (which takes effect as usual);
`stopped` is true once the ramp is over (the controller then holds the robot where it is). All
times are robot time (measurement stamps), so lockstep runs stay deterministic. Experiments
that schedule their whole plan ahead run with the timeout off (0).
"""
from __future__ import annotations

import bisect
import math

import numpy as np


class ReferenceSchedule:
    """Pending and current reference velocity for ``n_axes`` axes (m/s)."""

    def __init__(self, n_axes: int = 3, max_pending: int = 10000):
        self.n_axes = n_axes
        self.max_pending = max_pending
        self.current = np.zeros(n_axes)
        self.current_stamp_ns = -1
        self._pending: list[tuple[int, int, np.ndarray]] = []   # (stamp, seq, value)
        self._seq = 0
        self.received = 0
        self.fresh_ns = -1            # robot time of the newest message (receipt or stamp)
        self.timed_out = False        # the stream stopped: Vr ramped towards zero
        self.stopped = False          # ... and the ramp is over: Vr = 0
        self.timeouts = 0
        self.rejected = 0
        self.stale = 0
        self.last_rejection = ''

    @property
    def any_received(self) -> bool:
        return self.received > 0

    @property
    def pending(self) -> int:
        return len(self._pending)

    def add(self, stamp_ns: int, value, now_ns: int) -> bool:
        """
        Queue `value` (m/s per axis) for `stamp_ns`; False for a bad message.

        `stamp_ns` 0 means now; `now_ns` is the newest measurement stamp seen. A bad message sets
        `last_rejection`.
        """
        value = np.asarray(value, float)
        if value.shape != (self.n_axes,) or not np.isfinite(value).all():
            self.rejected += 1
            self.last_rejection = f'non-finite or malformed reference {value.tolist()}'
            return False
        if stamp_ns < 0:
            self.rejected += 1
            self.last_rejection = f'negative stamp {stamp_ns} ns'
            return False
        if stamp_ns == 0:
            stamp_ns = max(now_ns, self.current_stamp_ns, 0)
        if stamp_ns < self.current_stamp_ns:
            self.stale += 1
            self.last_rejection = (f'reference stamped {stamp_ns * 1e-9:.6f} s is older than '
                                   f'the one in effect ({self.current_stamp_ns * 1e-9:.6f} s)')
            return False
        if len(self._pending) >= self.max_pending:
            self.rejected += 1
            self.last_rejection = f'more than {self.max_pending} pending references'
            return False
        self._seq += 1
        bisect.insort(self._pending, (stamp_ns, self._seq, value))
        self.received += 1
        self.fresh_ns = max(self.fresh_ns, now_ns, stamp_ns)
        return True

    def at(self, stamp_ns: int, timeout_ns: int = 0, ramp_ns: int = 0) -> np.ndarray:
        """
        Return the reference in effect at measurement stamp `stamp_ns` (applies what is due).

        With ``timeout_ns > 0`` a stopped stream ramps to zero (see the module docstring).
        """
        if self._pending and self._pending[0][0] <= stamp_ns:
            i = bisect.bisect_right(self._pending, (stamp_ns, math.inf))
            due = self._pending[:i]
            del self._pending[:i]
            stamp, _, value = due[-1]
            self.current = value
            self.current_stamp_ns = stamp
        self.stopped = False
        if timeout_ns <= 0 or self.fresh_ns < 0:
            self.timed_out = False
            return self.current
        late = stamp_ns - self.fresh_ns - timeout_ns
        if late <= 0:
            self.timed_out = False
            return self.current
        if not self.timed_out:
            self.timed_out = True
            self.timeouts += 1
        if late >= ramp_ns:
            self.stopped = True
            return np.zeros(self.n_axes)
        return self.current * (1.0 - late / ramp_ns)

    def clear(self) -> None:
        """Forget pending references and return to Vr = 0."""
        self._pending.clear()
        self.current = np.zeros(self.n_axes)
        self.timed_out = False
        self.stopped = False
