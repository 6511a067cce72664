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

A stream that stops is a stopped input (`at` with ``timeout_ns > 0``). A message is fresh on
two clocks: in robot time from the robot time it was taken (the newest measurement stamp
then) or, if later, its own stamp; and in receipt time (the DDS ``received_timestamp``, host
clock) from when it arrived. The stream has stopped once the newest message is older than
``timeout_ns`` on BOTH: robot time at the measurement answered, and the receipt time of that
measurement against the newest reference's. Robot time counts each step between answered
measurements up to `MAX_STEP_NS` (0.1 s): a longer one is a gap in which the controller
received nothing, references included, so it is not silence of the stream. A controller that
lags (descheduled on a loaded machine, then answering a backlog of measurements whose stamps
run ahead of the references queued behind them) or a robot whose stamps jump ahead (a
real-time robot that skipped periods) moves robot time past a reference that arrived in
time; the gap rule and the receipt clock say it did (a reference taken before a backlog of
older measurements has a negative receipt age: fresh). Without receipt times (none given),
or with a receipt clock that stepped back (an age below ``-timeout_ns``), robot time alone
decides. Then ``Vr`` ramps linearly to zero over ``ramp_ns`` (the ramp runs on the younger
of the two ages) and stays there until the next message (which takes effect as usual);
`stopped` is true once the ramp is over (the controller then holds the robot where it is).
Robot time alone would keep a lockstep run deterministic, the receipt clock does not:
experiments that schedule their whole plan ahead run with the timeout off (0), and then
neither clock is read.

A reference belongs to one run of one robot (`invalidate`): when the robot restarts or is
reset, pending and current references are dropped (``Vr = 0``) and `awaiting` names why until
a message arrives after it; after a restart (a new run) `any_received` is false until then, as
at start-up.
"""
from __future__ import annotations

import bisect
import math

import numpy as np

MAX_STEP_NS = 100_000_000
"""The most robot time one step between answered measurements adds to a reference's age
(ns): 0.1 s, the period of the slowest stream the contract accepts (10 Hz). A longer step is a
gap in which the controller received nothing (it was descheduled, the robot skipped periods):
the references sent meanwhile are still on their way, so it does not count as silence."""


class ReferenceSchedule:
    """Pending and current reference velocity for ``n_axes`` axes (m/s)."""

    def __init__(self, n_axes: int = 3, max_pending: int = 10000):
        self.n_axes = n_axes
        self.max_pending = max_pending
        self.current = np.zeros(n_axes)
        self.current_stamp_ns = -1
        self._pending: list[tuple[int, int, np.ndarray]] = []   # (stamp, seq, value)
        self._seq = 0
        self.received = 0             # accepted since start-up or the last `invalidate`
        self.fresh_ns = -1            # robot time of the newest message (receipt or stamp)
        self.fresh_rx_ns = 0          # receipt time of the newest message (0: unknown)
        self._skipped_ns = 0          # robot time of the gaps since then, beyond MAX_STEP_NS
        self._fresh_at_next = False   # taken before any measurement: fresh from the next one
        self._last_at_ns: int | None = None
        self.timed_out = False        # the stream stopped: Vr ramped towards zero
        self.stopped = False          # ... and the ramp is over: Vr = 0
        self.timeouts = 0
        self.rejected = 0
        self.stale = 0
        self.last_rejection = ''
        self.awaiting = ''            # why a fresh reference is needed ('' : none)
        self.invalidations = 0

    @property
    def any_received(self) -> bool:
        """Whether a message arrived since start-up or the last `invalidate`."""
        return self.received > 0

    @property
    def pending(self) -> int:
        return len(self._pending)

    def add(self, stamp_ns: int, value, now_ns: int, received_ns: int = 0) -> bool:
        """
        Queue `value` (m/s per axis) for `stamp_ns`; False for a bad message.

        `stamp_ns` 0 means now; `now_ns` is the newest measurement stamp seen; `received_ns`
        the message's receipt time (ns, host clock; 0: unknown). A bad message sets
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
        now = stamp_ns == 0
        if now:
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
        self.awaiting = ''
        self.fresh_ns = max(self.fresh_ns, now_ns, stamp_ns)
        self._fresh_at_next = now and now_ns <= 0
        self._skipped_ns = 0
        if received_ns > 0:
            self.fresh_rx_ns = max(self.fresh_rx_ns, received_ns)
        return True

    def at(self, stamp_ns: int, timeout_ns: int = 0, ramp_ns: int = 0,
           received_ns: int = 0) -> np.ndarray:
        """
        Return the reference in effect at measurement stamp `stamp_ns` (applies what is due).

        With ``timeout_ns > 0`` a stopped stream ramps to zero (see the module docstring);
        `received_ns` is the measurement's receipt time (ns, host clock; 0: unknown).
        """
        if self._pending and self._pending[0][0] <= stamp_ns:
            i = bisect.bisect_right(self._pending, (stamp_ns, math.inf))
            due = self._pending[:i]
            del self._pending[:i]
            stamp, _, value = due[-1]
            self.current = value
            self.current_stamp_ns = stamp
        self.stopped = False
        if self._fresh_at_next:       # no robot time yet when it came: fresh from now
            self.fresh_ns, self._fresh_at_next = max(self.fresh_ns, stamp_ns), False
        last, self._last_at_ns = self._last_at_ns, stamp_ns
        if last is not None and last >= self.fresh_ns and stamp_ns - last > MAX_STEP_NS:
            self._skipped_ns += stamp_ns - last - MAX_STEP_NS
        if timeout_ns <= 0 or self.fresh_ns < 0:
            self.timed_out = False
            return self.current
        late = stamp_ns - self.fresh_ns - self._skipped_ns - timeout_ns
        age_rx = received_ns - self.fresh_rx_ns      # < 0: it arrived after the measurement
        if received_ns > 0 and self.fresh_rx_ns > 0 and age_rx > -timeout_ns:
            late = min(late, age_rx - timeout_ns)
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

    def invalidate(self, reason: str, new_run: bool = True) -> int:
        """
        Drop every reference (`clear`): the next one in effect must arrive after this.

        `reason` (e.g. ``'the robot restarted'``) is kept in `awaiting` until then; stamps
        and freshness start again (a restarted robot's clock may start again at 0). With
        `new_run`, `any_received` is false until then, as at start-up. Returns the number of
        pending references dropped.
        """
        dropped = len(self._pending)
        self.clear()
        self.current_stamp_ns = -1
        self.fresh_ns = -1
        self.fresh_rx_ns = 0
        self._skipped_ns = 0
        self._last_at_ns = None
        if new_run:
            self.received = 0
        self.awaiting = reason
        self.invalidations += 1
        return dropped
