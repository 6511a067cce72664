"""
Benchmark of the closed loop: robot_emulator + dob_controller as separate processes.

Real time (500 Hz and 1 kHz, realistic preset, proposed model): the emulator publishes each
period on the wall clock, the controller answers. The controller measures, per answer, the
time from the measurement's DDS *source timestamp* (taken by the emulator when it publishes)
to its own publish of the command, on the same host clock, and reports p50/p99/max and the
commands later than one period on /diagnostics; the bench reads them at the end of the window
(no third process subscribing at the loop rate, which on 2 cores would distort the figures):

- latency: measurement published -> command published (DDS delivery to the controller, its
  executor, the DOB, the publish); the delivery back to the emulator is not included;
- late: a command published more than one period after its measurement (the emulator has
  then moved on and holds); the emulator's own missed periods and lateness are reported too;
- CPU per node: utime + stime from /proc over the measured window, % of one core.

Lockstep: emulator (lockstep:=true) + controller, speed as simulated time per wall time read
from the emulator's /diagnostics, and the same loop in one process (emulator core +
controller core, no DDS) as the ceiling.

Usage: python bench/bench_closed_loop.py [--seconds S] [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import os
import random
import sys
import time
from pathlib import Path

from dob_control import paper


ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'test'))


def _env():
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(30, 180)))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_STATIC_PEERS', None)


def _cpu_s(pid: int) -> float:
    fields = open(f'/proc/{pid}/stat').read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


class Probe:
    """Only /diagnostics (about 1 Hz per node) and the reference publisher."""

    def __init__(self):
        from ros_harness import GraphProbe
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import TwistStamped
        self.g = GraphProbe('bench_probe')
        n = self.g.node
        self.diag = {}
        n.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50)
        self.pub_ref = n.create_publisher(TwistStamped, '/dob_controller/reference_velocity', 10)
        self.TwistStamped = TwistStamped

    def _on_diag(self, msg):
        for st in msg.status:
            self.diag[st.name] = {kv.key: kv.value for kv in st.values}

    def reference(self, vx):
        m = self.TwistStamped()
        m.twist.linear.x = float(vx)
        self.pub_ref.publish(m)

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.g.spin_once(0.05)

    def close(self):
        self.g.close()


def _start(rate_hz, lockstep, log_dir):
    from ros_harness import NodeProcess
    emu = NodeProcess('robot_emulator', params=dict(
        lockstep=lockstep, preset='realistic', rate_hz=float(rate_hz), seed=1,
        command_timeout_s=0.5), log_dir=log_dir)
    ctl = NodeProcess('dob_controller', params=dict(
        nominal_model='proposed', tau_n=paper.EXPERIMENT_TAU_N_S,
        q_cutoff_hz=paper.TAU_SWEEP_FQ_HZ, rate_hz=float(rate_hz),
        measurement_timeout_s=0.5), log_dir=log_dir)
    return emu, ctl


def bench_realtime(rate_hz, seconds, log_dir):
    """
    `seconds` of measured window.

    The controller's latency window holds the last 5000 answers, so the figures cover the last
    min(seconds, 5000 / rate_hz) s (10 s at 500 Hz, 5 s at 1 kHz).
    """
    probe = Probe()
    emu, ctl = _start(rate_hz, False, log_dir)
    try:
        probe.g.wait_for_node('/robot_emulator', 60)
        probe.g.wait_for_node('/dob_controller', 60)
        probe.g.wait_for_subscriber(probe.pub_ref, 30)
        probe.reference(paper.STEP_SLOW_M_S)
        probe.spin_for(3.0)                      # settle: discovery, first commands
        probe.diag.clear()
        probe.spin_for(1.2)
        d0 = dict(probe.diag.get('dob_controller: loop', {}))
        e0 = dict(probe.diag.get('robot_emulator', {}))
        c0 = {n: _cpu_s(p.pid) for n, p in (('robot_emulator', emu), ('dob_controller', ctl))}
        w0 = time.monotonic()
        probe.spin_for(seconds)
        probe.diag.clear()
        probe.g.spin_until(lambda: 'dob_controller: loop' in probe.diag
                           and 'robot_emulator' in probe.diag, 5, 'diagnostics')
        wall = time.monotonic() - w0
        c1 = {n: _cpu_s(p.pid) for n, p in (('robot_emulator', emu), ('dob_controller', ctl))}
        alive = emu.alive() and ctl.alive()
    finally:
        ctl.stop()
        emu.stop()
        probe.close()
    d = probe.diag['dob_controller: loop']
    e = probe.diag['robot_emulator']
    answered = int(d['answered']) - int(d0.get('answered', 0))
    return {
        'rate_hz': rate_hz, 'seconds': round(wall, 2),
        'answered_per_s': round(answered / wall, 1),
        'latency_us': {k: float(d[f'measurement_to_command_{k}_us'])
                       for k in ('p50', 'p99', 'max')},
        'latency_window_answers': int(d['latency_window_samples']),
        'late_commands': int(d['late_commands']) - int(d0.get('late_commands', 0)),
        'controller_callback_us': {k: float(d[f'callback_latency_{k}_us'])
                                   for k in ('p50', 'p99', 'max')},
        'emulator_missed_periods': int(e['missed_periods']) - int(e0.get('missed_periods', 0)),
        'emulator_period_lateness_us': {k: e.get(f'period_lateness_us_{k}')
                                        for k in ('p50', 'p99', 'max')},
        'cpu_pct_of_one_core': {n: round(100 * (c1[n] - c0[n]) / wall, 1) for n in c0},
        'nodes_alive': alive,
    }


def bench_lockstep(seconds, log_dir):
    probe = Probe()
    emu, ctl = _start(paper.RATE_HZ, True, log_dir)
    try:
        probe.g.wait_for_node('/robot_emulator', 60)
        probe.g.wait_for_node('/dob_controller', 60)
        probe.g.wait_for_subscriber(probe.pub_ref, 30)
        probe.reference(paper.STEP_SLOW_M_S)
        probe.g.spin_until(lambda: float(probe.diag.get('robot_emulator', {}).get(
            'sim_time_s', 0)) > 0.5, 60, 'the lockstep run to start')
        s0, w0 = float(probe.diag['robot_emulator']['sim_time_s']), time.monotonic()
        c0 = {n: _cpu_s(p.pid) for n, p in (('robot_emulator', emu), ('dob_controller', ctl))}
        probe.spin_for(seconds)
        # the diagnostics arrive about once per second: take the newest
        s1, w1 = float(probe.diag['robot_emulator']['sim_time_s']), time.monotonic()
        c1 = {n: _cpu_s(p.pid) for n, p in (('robot_emulator', emu), ('dob_controller', ctl))}
    finally:
        ctl.stop()
        emu.stop()
        probe.close()
    wall = w1 - w0
    return {'rate_hz': paper.RATE_HZ, 'x_real_time': round((s1 - s0) / wall, 2),
            'steps_per_s': round((s1 - s0) * paper.RATE_HZ / wall, 1),
            'cpu_pct_of_one_core': {n: round(100 * (c1[n] - c0[n]) / wall, 1) for n in c0}}


def bench_in_process(steps=3000):
    from robot_emulator.emulator import Config, Emulator
    from robot_emulator.safety import Command
    from dob_control.command_integrator import CommandIntegrator
    from dob_control.controller_params import validate
    emu = Emulator(Config.from_preset('realistic', seed=1, lockstep=True))
    ig = CommandIntegrator(validate(dict(nominal_model='proposed', tau_n=paper.EXPERIMENT_TAU_N_S,
                                         q_cutoff_hz=paper.TAU_SWEEP_FQ_HZ)))
    ig.add_reference(0, [paper.STEP_SLOW_M_S, 0, 0])
    out = emu.outputs()
    t_ctl = 0.0
    t0 = time.perf_counter()
    for _ in range(steps):
        a0 = time.perf_counter()
        ig.on_pose(out.position, out.orientation)
        a = ig.on_velocity(out.stamp_ns, out.velocity)
        t_ctl += time.perf_counter() - a0
        emu.submit(Command('base_link', out.stamp_ns, a.position, a.orientation))
        out = emu.advance(a.position)
    total = time.perf_counter() - t0
    return {'steps_per_s': round(steps / total, 1), 'x_real_time': round(steps / total / 500, 2),
            'controller_core_us_per_step': round(t_ctl / steps * 1e6, 1),
            'emulator_core_us_per_step': round((total - t_ctl) / steps * 1e6, 1)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=20.0, help='measured window per case')
    ap.add_argument('--json', type=Path, help='also write the figures to this file')
    args = ap.parse_args(argv)
    _env()
    log_dir = Path(os.environ.get('BENCH_LOG_DIR', '/tmp/bench_closed_loop'))
    res = {'machine_cpus': os.cpu_count()}
    res['in_process'] = bench_in_process()
    print('in process (no DDS):', res['in_process'], flush=True)
    res['lockstep'] = bench_lockstep(min(args.seconds, 15.0), log_dir)
    print('lockstep over DDS:', res['lockstep'], flush=True)
    for rate in (500.0, 1000.0):
        r = bench_realtime(rate, args.seconds, log_dir)
        res[f'realtime_{int(rate)}hz'] = r
        print(f'real time {rate:g} Hz:', json.dumps(r), flush=True)
    ok = res['realtime_500hz']['latency_us'] and res['realtime_500hz']['latency_us']['p99'] < 1000
    print(f"target p99 < 1 ms at 500 Hz: {'met' if ok else 'NOT met'}")
    if args.json:
        args.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
