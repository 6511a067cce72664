"""
What the `dob_controller` node reports, without ROS: its /diagnostics status, logs and figures.

One status ``<namespace>/dob_controller: loop`` (docs/reference.md §5.4), at 1 Hz and within
0.2 s of a change of condition (`ConditionChanges`). Its level and message (`report`), first
match wins:

1. ERROR ``robot fault: <the robot's status>`` while a robot fault is in force;
2. the first of `CommandIntegrator.conditions` at its level (worst first: ERROR ``rate
   mismatch`` while the robot's stamps say another rate than ``rate_hz``, then WARN: HOLD,
   waiting for a fresh reference after a restart or reset, ``enabled: false``, a stalled
   axis, a reference time-out);
3. WARN ``waiting for a first reference`` / ``waiting for measurements`` before the first
   answer;
4. OK ``running``, or WARN when the median step between answered stamps (over the last 500,
   once more than 10) differs from ``1/rate_hz`` by more than 1 %.

Its values, in this order: the model figures, the loop figures of `LoopStatistics` (the
callback time and the measurement-to-command latency p50/p99/p99.9/max in us over the last
5000 answers (keys ``..._p99_9_us`` for p99.9), from the measurement's DDS source timestamp
to the command's publish on the same host clock;
``run_measurement_to_command_p50/_p99/_p99_9/_max_us`` the same latency over the whole run
(5 us bins, upper edges); the deadline of each answer is one period after its measurement
was sent: ``late_commands`` missed it, ``commands_on_time`` met it (whole run; the lateness
of an answer is its latency minus the period, so it is not reported again); the median stamp
step), the reference schedule, the last event, every condition, the
robot's own status, the stalled axes and command lead, then `CommandIntegrator.counts` and,
once answering, the last ``vr``, ``vi``, ``d_hat``.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from dob_control.common.loop_health import SUMMARY_PERCENTILES, Histogram, Window, key_suffix
from dob_control.common.poses import AXES
from dob_control.common.robot_fault import ERROR, OK, WARN


RUN_BIN_US = 5.0
RUN_BINS = 10001
"""The whole run's latency histogram: 5 us bins up to 50 ms (the last one holds the rest)."""


class LoopStatistics:
    """
    Timing of the answers (us) and the step between answered stamps (ns).

    Parameters
    ----------
    period_s : float
        The interface period ``1/rate_hz`` (s): a command later than that is late.
    window : int
        Answers in the latency windows.
    steps : int
        Stamp steps in the period estimate.

    """

    def __init__(self, period_s: float, window: int = 5000, steps: int = 500):
        self.callback_us = Window(window)      # callback entry -> command sent
        self.m2c_us = Window(window)           # measurement sent -> command sent
        self.m2c_run = Histogram(RUN_BIN_US, RUN_BINS)   # the same, whole run
        self.steps_ns = Window(steps)
        self.late = 0
        self.timed = 0                         # answers with a source timestamp
        self._period_us = period_s * 1e6
        self._last_stamp: int | None = None

    def snapshot(self) -> 'LoopStatistics':
        """Return a copy to summarise outside the hot path's lock (`values` takes ~1 ms)."""
        s = LoopStatistics.__new__(LoopStatistics)
        s.__dict__.update(self.__dict__)
        s.callback_us, s.m2c_us = self.callback_us.copy(), self.m2c_us.copy()
        s.steps_ns = self.steps_ns.copy()
        s.m2c_run = self.m2c_run.copy()
        return s

    def answered(self, stamp_ns: int, callback_us: float | None = None,
                 m2c_us: float | None = None) -> None:
        """
        Count one answer to the measurement stamped `stamp_ns`.

        `callback_us` is None for a pending measurement answered later (on its pose or
        reference): not timed and no stamp step. `m2c_us` is None without a source timestamp.
        """
        if callback_us is not None:
            self.callback_us.add(callback_us)
            if m2c_us is not None:
                self.m2c_us.add(m2c_us)
                self.m2c_run.add(m2c_us)
                self.timed += 1
                if m2c_us > self._period_us:
                    self.late += 1
            if self._last_stamp is not None:
                self.steps_ns.add(stamp_ns - self._last_stamp)
        self._last_stamp = stamp_ns

    def median_step_ns(self) -> float:
        """Return the median step between answered stamps (ns; 0 before two)."""
        steps = self.steps_ns.values()
        return float(np.median(steps)) if steps.size else 0.0

    def values(self) -> dict:
        """Return the loop figures of /diagnostics (text with one decimal, us; ms)."""
        cb, m2c = self.callback_us.summary(), self.m2c_us.summary()
        kv = {f'callback_latency_{key_suffix(q)}_us': f'{cb[q]:.1f}' for q in cb}
        kv.update({f'measurement_to_command_{key_suffix(q)}_us': f'{m2c[q]:.1f}' for q in m2c})
        run = self.m2c_run
        for q in SUMMARY_PERCENTILES:
            edge = run.percentile(q)
            kv[f'run_measurement_to_command_{key_suffix(f"p{q:g}")}_us'] = (
                f'{edge:.0f}' if edge is not None else '0')
        kv['run_measurement_to_command_max_us'] = f'{run.max_us:.1f}'
        kv.update({
            'late_commands': self.late,
            'commands_on_time': self.timed - self.late,
            'latency_window_samples': len(self.m2c_us),
            'measured_period_median_ms': f'{self.median_step_ns() * 1e-6:.4f}',
        })
        return kv


class EventLog:
    """The last events (for ``last_event``) and a per-key limit on repeated log lines."""

    def __init__(self, size: int = 20):
        self._events: deque = deque(maxlen=size)
        self._times: dict[str, float] = {}

    def add(self, text: str) -> None:
        self._events.append(text)

    @property
    def last(self) -> str:
        return self._events[-1] if self._events else ''

    def due(self, key: str, now_s: float, interval_s: float = 1.0) -> bool:
        """Whether a line of kind `key` may be logged at `now_s` (s): one per `interval_s`."""
        if now_s - self._times.get(key, -1e9) >= interval_s:
            self._times[key] = now_s
            return True
        return False


class ConditionChanges:
    """
    The lines to log when the conditions change, and whether to report at once.

    At once means at most once per `min_interval_s` (s); the 1 Hz report comes anyway.
    """

    def __init__(self, min_interval_s: float = 0.2):
        self.current: list[tuple[int, str]] = []
        self.min_interval_s = min_interval_s
        self._last_report = -1e9

    def update(self, conditions: list[tuple[int, str]],
               now_s: float) -> tuple[list[tuple[int, str]], bool]:
        """
        Take `conditions` (`CommandIntegrator.conditions`) at `now_s` (s).

        Returns ``(lines, report_now)``: each new condition at its level, and ``running: ...
        cleared`` (OK) when the last ones cleared.
        """
        if conditions == self.current:
            return [], False
        lines = [c for c in conditions if c not in self.current]
        if not conditions and self.current:
            cleared = ', '.join(t.split(':')[0] for _, t in self.current)
            lines.append((OK, f'running: {cleared} cleared'))
        self.current = conditions
        if now_s - self._last_report >= self.min_interval_s:
            self._last_report = now_s
            return lines, True
        return lines, False


def _level_and_message(ig, fault_reason: str, conditions):
    if ig.faulted:
        return ERROR, f'robot fault: {fault_reason}'
    if conditions:
        return max(WARN, conditions[0][0]), conditions[0][1]
    if ig.last_answer is None:
        return WARN, ('waiting for a first reference' if ig.counts['waiting_reference'] else
                      'waiting for measurements')
    return OK, 'running'


def _period_check(level: int, message: str, rate_hz: float, stats: LoopStatistics):
    period_ns = 1e9 / rate_hz
    median = stats.median_step_ns()
    if len(stats.steps_ns) > 10 and abs(median - period_ns) > 0.01 * period_ns and level == OK:
        return WARN, (f'measurement period {median * 1e-6:.3f} ms does not match rate_hz '
                      f'{rate_hz:g}')
    return level, message


@dataclass(frozen=True)
class StateReport:
    """The part of a status read from the integrator (under the node's lock; see `report`)."""

    level: int
    message: str
    head: dict           # the model figures
    tail: dict           # everything after the loop figures
    rate_hz: float


def state_report(ig, fault_reason: str, robot_problem: str, last_event: str) -> StateReport:
    """
    Return the integrator's part of `report`: cheap, taken under the hot path's lock.

    The loop figures (`LoopStatistics.values`, about 1 ms of percentiles) are added by
    `with_loop_figures` from a `LoopStatistics.snapshot`, outside that lock.
    """
    conditions = ig.conditions()
    level, message = _level_and_message(ig, fault_reason, conditions)
    values = ig.config.values
    head = {
        'nominal_model': values['nominal_model'], 'q_cutoff_hz': values['q_cutoff_hz'],
        'tau_n': values['tau_n'], 'enabled': values['enabled'],
        'axes': ','.join(a for a, on in zip(AXES, values['axes']) if on),
    }
    tail = {
        'pending_references': ig.references.pending,
        'references_rejected': ig.references.rejected + ig.references.stale,
        'last_event': last_event,
        'conditions': ' | '.join(t for _, t in conditions) or 'none',
        'robot_status': robot_problem or 'ok',
        'stalled_axes': ','.join(a for a, s in zip(AXES, ig.guard.stalled) if s),
        'command_lead_m': np.round(ig.guard.last_lead, 6).tolist(),
        'reference_timed_out': ig.references.timed_out,
    }
    tail.update(ig.counts)
    if ig.last_answer is not None:
        a = ig.last_answer
        tail.update(vr=np.round(a.vr, 6).tolist(), vi=np.round(a.vi, 6).tolist(),
                    d_hat=np.round(a.d_hat, 6).tolist())
    return StateReport(level, message, head, tail, values['rate_hz'])


def with_loop_figures(state: StateReport, stats: LoopStatistics) -> tuple[int, str, dict]:
    """Complete `state` with the loop figures of `stats`: the status of `report`."""
    level, message = _period_check(state.level, state.message, state.rate_hz, stats)
    return level, message, {**state.head, **stats.values(), **state.tail}


def report(ig, fault_reason: str, robot_problem: str, stats: LoopStatistics,
           last_event: str) -> tuple[int, str, dict]:
    """
    Return the status ``(level, message, values)`` of the module docstring.

    Parameters
    ----------
    ig : CommandIntegrator
        The controller's integrator (its state, conditions, counts and parameters).
    fault_reason, robot_problem : str
        `RobotFault.reason` and `RobotFault.problem`.
    stats : LoopStatistics
        The answers' timing.
    last_event : str
        `EventLog.last`.

    Notes
    -----
    The node builds the same in two halves, `state_report` under its lock and
    `with_loop_figures` outside it.

    """
    return with_loop_figures(state_report(ig, fault_reason, robot_problem, last_event), stats)


__all__ = ['LoopStatistics', 'EventLog', 'ConditionChanges', 'StateReport', 'state_report',
           'with_loop_figures', 'report']
