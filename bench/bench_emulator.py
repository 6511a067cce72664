#!/usr/bin/env python3
"""
Benchmark of the robot_emulator: compute per step, lockstep speed, real-time jitter.

Each figure is printed beside a baseline measured in the same run:

1. Emulator compute per step (submit + advance, in process, no ROS), linear and realistic
   presets, against two naive ways to integrate the same 15-state loop over one period:
   ``scipy.signal.lsim`` per step (20 points, the delay switch on the grid) and forward Euler
   with 100 fine steps per period.
2. Lockstep speed over DDS as a multiple of real time (one command per step, a lean client
   waiting on a wait set), against a trivial echo server with the same client: the
   rclpy + DDS round-trip floor on this machine.
3. Real-time mode at 500 Hz and 1 kHz with a client answering every period: wake-up
   lateness against the absolute deadlines (p50/p99/max, from the node's /diagnostics, whole
   run) and missed periods; beside it the lateness of a bare ``time.sleep`` loop at the same
   rate in this process (the OS + Python floor).

Usage: python bench/bench_emulator.py [--duration 10] [--steps 5000] [--rt-priority 50]
       (--duration 60 for minute-long real-time runs; --rt-priority runs the
       emulator's periodic thread under SCHED_FIFO, as a real-time deployment would).
Runs on a private ROS domain limited to localhost.
"""
from __future__ import annotations

import argparse
import os
import random
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'test'))
os.environ['ROS_DOMAIN_ID'] = str(random.SystemRandom().randint(201, 232))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import numpy as np  # noqa: E402
from scipy import signal  # noqa: E402

ECHO = r"""
import sys, time, rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.qos import QoSProfile
from geometry_msgs.msg import PoseStamped
rclpy.init(); n = rclpy.create_node('robot_emulator', start_parameter_services=False)
Q = QoSProfile(depth=10)
pub = n.create_publisher(PoseStamped, '/robot/pose', Q,
                         event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
sub = n.create_subscription(PoseStamped, '/robot/pose_command', lambda m: None, Q,
                            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, n.context.handle); h = sub.handle
m = PoseStamped(); k = 0
while rclpy.ok():
    ws.clear_entities(); ws.add_subscription(h); ws.wait(int(5e7))
    got = False
    while h.take_message(PoseStamped, False) is not None:
        got = True
    if got:
        k += 1
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 2000000, 1000000000)
    pub.publish(m)
"""


# ---- 1. compute per step ---------------------------------------------------------------
def bench_compute(steps: int) -> None:
    from dob_control.control import paper
    from robot_emulator.axis_dynamics import continuous_matrices
    from robot_emulator.emulator import Config, Emulator
    from robot_emulator.safety import Command
    print('1. emulator compute per step (submit + advance), in process')
    res = {}
    for preset in ('linear', 'realistic'):
        e = Emulator(Config.from_preset(preset, lockstep=True))
        p = e.outputs().position.copy()
        d = np.array([paper.STEP_SLOW_M_S * e.T, 0, 0])
        n = min(steps, 2000)  # 0.157 m along x: stays inside the reach
        ts = []
        for k in range(n):
            p = p + d * np.cos(k / 500)
            t0 = time.perf_counter()
            v = e.submit(Command('base_link', e.stamp_ns, p, e.orientation))
            e.advance(p if v.ok else None)
            ts.append(time.perf_counter() - t0)
        ts = np.array(ts) * 1e6
        res[preset] = np.median(ts)
        print(f'   {preset:9s}: p50 {np.median(ts):7.1f} us  p99 {np.percentile(ts, 99):7.1f} us')
    # near the singularity stop the target's singular values are computed at every command
    # (elsewhere a Lipschitz bound spares them): linear, holding 1 mm short of the stop
    e = Emulator(Config.from_preset('linear', lockstep=True))
    p = e.outputs().position.copy()
    for k in range(int(0.297 / (0.05 * e.T))):
        p = p + [0.05 * e.T, 0, 0]
        e.advance(p)
    ts = []
    for k in range(min(steps, 2000)):
        q = p + [1e-4 * np.sin(k / 50), 0, 0]
        t0 = time.perf_counter()
        v = e.submit(Command('base_link', e.stamp_ns, q, e.orientation))
        e.advance(q if v.ok else None)
        ts.append(time.perf_counter() - t0)
    ts = np.array(ts) * 1e6
    print(f'   at limit : p50 {np.median(ts):7.1f} us  p99 {np.percentile(ts, 99):7.1f} us '
          f'(linear, sigma_min {e.sigma_min:.3f}, min_sigma {e.cfg.min_sigma:g})')
    e = Emulator(Config.from_preset('linear'))
    A, B = continuous_matrices(e.loop.fig)
    T = e.T
    sys_ss = signal.StateSpace(A, B, np.eye(15), np.zeros((15, 9)))
    t = np.linspace(0, T, 21)
    x = np.zeros(15)
    n = 200
    t0 = time.perf_counter()
    for k in range(n):
        u = np.zeros((21, 9))
        u[10:, 0] = 0.01  # the delayed switch at T/2
        _, _, xs = signal.lsim(sys_ss, u, t, X0=x, interp=False)
        x = xs[-1]
    lsim_us = (time.perf_counter() - t0) / n * 1e6
    t0 = time.perf_counter()
    h = T / 100
    x = np.zeros(15)
    w = np.zeros(9)
    for k in range(n):
        for j in range(100):
            w[0] = 0.01 if j >= 50 else 0.0
            x = x + h * (A @ x + B @ w)
    euler_us = (time.perf_counter() - t0) / n * 1e6
    print(f'   baseline scipy.signal.lsim per step: {lsim_us:7.1f} us  '
          f'(x{lsim_us / res["realistic"]:.1f} the realistic step, '
          f'x{lsim_us / res["linear"]:.1f} the linear step)')
    print(f'   baseline forward Euler, 100 sub-steps: {euler_us:7.1f} us  '
          f'(x{euler_us / res["realistic"]:.1f} the realistic step)')


# ---- 2. lockstep speed -------------------------------------------------------------------
class LeanClient:

    def __init__(self, node_name='bench_client'):
        import rclpy
        from geometry_msgs.msg import PoseStamped
        from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        from rclpy.qos import QoSProfile
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.rclpy = rclpy
        self.node = rclpy.create_node(node_name, context=self.ctx,
                                      start_parameter_services=False)
        Q = QoSProfile(depth=10)
        self.PoseStamped = PoseStamped
        self.pub = self.node.create_publisher(
            PoseStamped, '/robot/pose_command', Q,
            event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
        self.sub = self.node.create_subscription(
            PoseStamped, '/robot/pose', lambda m: None, Q,
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
        self.ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, self.ctx.handle)

    def wait_connected(self, timeout=30.0):
        t = time.monotonic() + timeout
        while (self.pub.get_subscription_count() == 0
               or self.node.count_publishers('/robot/pose') == 0):
            if time.monotonic() > t:
                raise TimeoutError('emulator not found')
            time.sleep(0.02)

    def run(self, steps=None, duration=None, on_receive=None):
        """Answer every new stamp with one command (position + 1 um/step along x)."""
        h = self.sub.handle
        cmd = self.PoseStamped()
        cmd.header.frame_id = 'base_link'
        last, count, t_first = None, 0, None
        end = None if duration is None else time.monotonic() + duration
        dx = 2e-6
        while (steps is None or count < steps) and (end is None or time.monotonic() < end):
            self.ws.clear_entities()
            self.ws.add_subscription(h)
            self.ws.wait(int(2e8))
            while True:
                info = h.take_message(self.PoseStamped, False)
                if info is None:
                    break
                m = info[0]
                if on_receive:
                    on_receive(time.monotonic())
                s = (m.header.stamp.sec, m.header.stamp.nanosec)
                if s == last:
                    continue
                last = s
                count += 1
                if t_first is None:
                    t_first = time.monotonic()
                    c0 = count
                cmd.header.stamp = m.header.stamp
                cmd.pose = m.pose
                if cmd.pose.orientation.w == 0 and cmd.pose.orientation.y == 0:
                    cmd.pose.orientation.w = 1.0
                cmd.pose.position.x += dx * (1 if (count // 20000) % 2 == 0 else -1)
                self.pub.publish(cmd)
        dt = time.monotonic() - t_first
        return (count - c0) / dt

    def diagnostics(self, timeout=5.0):
        from diagnostic_msgs.msg import DiagnosticArray
        got = []
        sub = self.node.create_subscription(DiagnosticArray, '/diagnostics', got.append, 10)
        from rclpy.executors import SingleThreadedExecutor
        ex = SingleThreadedExecutor(context=self.ctx)
        ex.add_node(self.node)
        t = time.monotonic() + timeout
        while not got and time.monotonic() < t:
            ex.spin_once(timeout_sec=0.1)
        ex.remove_node(self.node)
        self.node.destroy_subscription(sub)
        return {kv.key: kv.value for kv in got[-1].status[0].values} if got else {}

    def close(self):
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.ctx)


def start_emulator(params: dict):
    from ros_harness import NodeProcess
    return NodeProcess('robot_emulator', params=params, log_dir=Path('/tmp'))


def bench_lockstep(steps: int) -> None:
    print(f'2. lockstep over DDS, one command per step, {steps} steps, 500 Hz')
    echo = subprocess.Popen([sys.executable, '-c', ECHO], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        c = LeanClient()
        c.wait_connected()
        floor = c.run(steps=steps)
        c.close()
    finally:
        from signal import SIGTERM   # (`signal` here is scipy.signal)

        from ros_harness import stop_group
        stop_group(echo, 10.0, SIGTERM)
    print(f'   baseline trivial echo server: {floor:7.0f} steps/s = x{floor / 500:.2f} real time')
    for preset in ('linear', 'realistic'):
        proc = start_emulator({'lockstep': True, 'preset': preset})
        try:
            c = LeanClient()
            c.wait_connected()
            rate = c.run(steps=steps)
            diag = c.diagnostics()
            c.close()
        finally:
            proc.stop()
        print(f'   robot_emulator {preset:9s}: {rate:7.0f} steps/s = x{rate / 500:.2f} real time '
              f'({rate / floor * 100:.0f} % of the echo floor); node compute p50 '
              f'{diag.get("compute_us_p50", "?")} us')


# ---- 3. real time ------------------------------------------------------------------------
def sleep_loop_lateness(rate_hz: float, duration: float) -> np.ndarray:
    T = 1.0 / rate_hz
    t0 = time.monotonic()
    late = []
    k = 0
    while True:
        k += 1
        deadline = t0 + k * T
        if deadline - t0 > duration:
            break
        d = deadline - time.monotonic()
        if d > 0:
            time.sleep(d)
        late.append(time.monotonic() - deadline)
    return np.array(late) * 1e6


def bench_realtime(duration: float, priority: int) -> None:
    print(f'3. real time, {duration:g} s per rate, a client answering every period'
          + (f', emulator thread SCHED_FIFO {priority}' if priority else ''))
    for rate in (500.0, 1000.0):
        proc = start_emulator({'rate_hz': rate, 'command_timeout_s': 0.5,
                               'rt_priority': priority})
        try:
            c = LeanClient()
            c.wait_connected()
            arrivals = []
            c.run(duration=duration, on_receive=arrivals.append)
            diag = c.diagnostics()
            c.close()
        finally:
            proc.stop()
        gaps = np.diff(arrivals) * 1e3 if len(arrivals) > 2 else np.array([0.0])
        missed = int(diag.get('missed_periods', 0))
        total = int(diag.get('periods', 0)) + missed  # woken periods + caught-up periods
        print(f'   robot_emulator {rate:6.0f} Hz: lateness p50 '
              f'{diag.get("period_lateness_us_p50")}'
              f' us, p99 {diag.get("period_lateness_us_p99")} us, max '
              f'{diag.get("period_lateness_us_max_all")} us; missed periods '
              f'{missed} of {total}; client-side gap between '
              f'poses p99 {np.percentile(gaps, 99):.2f} ms, max {gaps.max():.2f} ms; '
              f'compute p50 {diag.get("compute_us_p50")} us')
        base = sleep_loop_lateness(rate, min(duration, 10.0))
        print(f'   baseline bare sleep loop {rate:6.0f} Hz: lateness p50 {np.median(base):.0f} us,'
              f' p99 {np.percentile(base, 99):.0f} us, max {base.max():.0f} us, late > 1 period:'
              f' {(base > 1e6 / rate).sum()} of {len(base)}')


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--duration', type=float, default=10.0,
                    help='seconds of each real-time run (60 for a minute-long run)')
    ap.add_argument('--steps', type=int, default=5000, help='lockstep steps per run')
    ap.add_argument('--only', choices=('compute', 'lockstep', 'realtime'))
    ap.add_argument('--rt-priority', type=int, default=0,
                    help='SCHED_FIFO priority of the emulator thread in the real-time runs')
    a = ap.parse_args()
    print(f'robot_emulator benchmark on {os.cpu_count()} cores, load average '
          f'{os.getloadavg()[0]:.2f}')
    if a.only in (None, 'compute'):
        bench_compute(a.steps)
    if a.only in (None, 'lockstep'):
        bench_lockstep(a.steps)
    if a.only in (None, 'realtime'):
        bench_realtime(a.duration, a.rt_priority)


if __name__ == '__main__':
    main()
