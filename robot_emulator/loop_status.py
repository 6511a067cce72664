"""
What the emulator node reports on ``/diagnostics``, without ROS (docs/reference.md §5.4).

`LoopHealth` holds the loop's timing statistics (`dob_control.loop_health`): the lateness of
every real-time period of the run (10 us bins up to 50 ms) and the compute time of the last
5000 steps. `status_values` gives the keys of the status under the node's lock, `timing_values`
the percentiles from copies outside it (the real-time thread must not wait for them), and
`status_level` the level and message.

Keys: mode, step, sim_time_s, pose, preset, fault, last_rejection, held_at_limit,
lockstep_timeouts, watchdog, missed_periods, periods, period_lateness_us_max_all,
dynamics_rebuilds, count_<code>, then compute_us_p50/_p99/_max and
period_lateness_us_p50/_p99.
"""
from __future__ import annotations

from dob_control.loop_health import Histogram, Window

LATENESS_BIN_US = 10.0
LATENESS_BINS = 5001  # 0 .. 50 ms, the last bin collects everything later
COMPUTE_WINDOW = 5000


class LoopHealth:
    """Timing of the node's loop: period lateness (whole run) and compute time (recent)."""

    def __init__(self):
        self.lateness = Histogram(LATENESS_BIN_US, LATENESS_BINS)
        self.compute = Window(COMPUTE_WINDOW)


def status_values(emu, *, lockstep: bool, watchdog_holding: bool, missed: int,
                  health: LoopHealth) -> dict:
    """Return the status keys that need the node's lock (everything but the percentiles)."""
    st = emu.status
    kv = {
        'mode': 'lockstep' if lockstep else 'real time',
        'step': str(emu.k),
        'sim_time_s': f'{emu.stamp_ns * 1e-9:.6f}',
        'pose': emu.pose.name, 'preset': emu.cfg.preset,
        'fault': st.fault or 'none',
        'last_rejection': f'{st.last_code}: {st.last_message}' if st.last_code else 'none',
        'held_at_limit': (f'{st.limit_code}: {st.limit_message}' if st.limit_code
                          else 'none'),
        # each lockstep hold is noted with the emulator (`loop_policy.hold_step`): its count
        'lockstep_timeouts': str(st.counts.get('lockstep_timeout', 0)),
        'watchdog': 'holding' if watchdog_holding else 'ok',
        'missed_periods': str(missed),
        'periods': str(health.lateness.total),
        'period_lateness_us_max_all': f'{health.lateness.max_us:.1f}',
        'dynamics_rebuilds': str(st.rebuilds),
    }
    for code, n in sorted(st.counts.items()):
        kv[f'count_{code}'] = str(n)
    return kv


def timing_values(compute: Window, lateness: Histogram) -> dict:
    """Return the compute-time and lateness percentiles (us) of copies taken under the lock."""
    kv = {}
    for q, value in compute.summary(empty=None).items():
        kv[f'compute_us_{q}'] = f'{value:.1f}'
    for q in (50, 99):
        edge = lateness.percentile(q)
        if edge is not None:
            kv[f'period_lateness_us_p{q}'] = f'{edge:.0f}'
    return kv


def status_level(fault: str | None, watchdog_holding: bool, last_code: str | None,
                 summary: str) -> tuple[str, str]:
    """Return ``('OK' | 'WARN' | 'ERROR', message)``: a fault, then the watchdog, then refusals."""
    if fault:
        return 'ERROR', f'FAULT: {fault}'
    if watchdog_holding:
        return 'WARN', 'command stream stopped: holding'
    if last_code:
        return 'WARN', summary
    return 'OK', 'running'


__all__ = ['LoopHealth', 'status_values', 'timing_values', 'status_level', 'LATENESS_BIN_US',
           'LATENESS_BINS']
