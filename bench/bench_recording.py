"""
Benchmark: recording throughput.

1. Library: `dob_control.recording.Recorder.write` (rclpy CDR serialisation, zstd chunks,
   unbuffered crash-safe stream) against the obvious baseline, mcap-ros2-support's
   ``Writer.write_message`` (pure-Python CDR encoder, same chunking and compression), on the
   robot's message mix (PoseStamped, TwistStamped, JointState per step). Messages/s, best of
   5, ratio.
2. Over DDS: the `identification` node (step mode, the recorder of the closed-loop runs) as its own
   process, fed `/robot/velocity` at increasing rates by this process (reliable, keep-last 1000 on
   the publisher, 5000 on the recorder); after each run the file is read back and counted. Reports
   the highest rate sustained with no loss. The 2 cores are shared with the publisher (and
   whatever else runs), so the figure is a lower bound for a dedicated recorder.

Usage: python bench/bench_recording.py [--rates 2000,5000,...] [--seconds S]
"""
from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def _messages(n_steps):
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from sensor_msgs.msg import JointState
    out = []
    names = [f'joint_{i}' for i in range(1, 7)]
    for k in range(n_steps):
        sec, nsec = divmod(k * 2_000_000, 1_000_000_000)
        p = PoseStamped()
        p.header.stamp.sec, p.header.stamp.nanosec, p.header.frame_id = sec, nsec, 'base_link'
        p.pose.position.x, p.pose.orientation.w = 0.9 + 1e-6 * k, 1.0
        v = TwistStamped()
        v.header.stamp.sec, v.header.stamp.nanosec = sec, nsec
        v.twist.linear.x = 1e-3 * (k % 100)
        j = JointState(name=names, position=[0.1 * i + 1e-6 * k for i in range(6)],
                       velocity=[1e-3 * i for i in range(6)])
        j.header.stamp.sec, j.header.stamp.nanosec = sec, nsec
        t = k * 2_000_000
        out += [('/robot/pose', t, p), ('/robot/velocity', t, v), ('/robot/joint_states', t, j)]
    return out


def bench_library(tmp: Path, n_steps=4000, repeat=5):
    from mcap_ros2.writer import Writer as Ros2Writer

    from dob_control.recording.definitions import message_definition, type_name

    from dob_control.recording.writer import Recorder
    msgs = _messages(n_steps)

    def ours():
        with Recorder(tmp / 'ours.mcap') as rec:
            for topic, t, m in msgs:
                rec.write(topic, m, t)

    def baseline():
        with open(tmp / 'base.mcap', 'wb') as f:
            w = Ros2Writer(f)
            schemas = {}
            for topic, t, m in msgs:
                name = type_name(m)
                s = schemas.get(name)
                if s is None:
                    s = schemas[name] = w.register_msgdef(name, message_definition(name))
                w.write_message(topic, s, m, log_time=t, publish_time=t)
            w.finish()

    res = {}
    for name, fn in (('ours', ours), ('baseline', baseline)):
        best = min(_timed(fn) for _ in range(repeat))   # best of: the cores are shared
        res[name] = len(msgs) / best
    return res, len(msgs)


def _timed(fn):
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def bench_dds(tmp: Path, rates, seconds):
    import rclpy
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from dob_control.recording.columns import read_stamped_vectors
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(100, 200)))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    exe = ROOT / '.venv' / 'bin' / 'identification'
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('bench_recording_publisher', context=ctx)
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    vel_pub = node.create_publisher(TwistStamped, '/robot/velocity', qos)
    pose_pub = node.create_publisher(PoseStamped, '/robot/pose', qos)
    # stands in for the controller: step mode insists the reference has a subscriber
    node.create_subscription(TwistStamped, '/dob_controller/reference_velocity',
                             lambda m: None, 10)
    results = []
    try:
        for rate in rates:
            n = int(rate * seconds)
            duration = n * 1e-6 + 1.0          # stamps: 1 us apart, end marker after
            out = tmp / f'dds_{rate}'
            proc = subprocess.Popen(
                [str(exe), '--ros-args', '-p', 'experiment:=step', '-p', "emulator_node:=''",
                 '-p', "controller_node:=''", '-p', f'output_dir:={out}', '-p',
                 'file_prefix:=bench', '-p', 'step_time_s:=0.5', '-p',
                 f'duration_s:={duration}'],
                stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
                start_new_session=True)
            try:
                deadline = time.monotonic() + 30
                while (vel_pub.get_subscription_count() == 0
                       or pose_pub.get_subscription_count() == 0):
                    if time.monotonic() > deadline:
                        raise RuntimeError('the recorder did not subscribe')
                    time.sleep(0.05)
                pose_pub.publish(PoseStamped())   # stamp 0: the run's time origin
                time.sleep(0.5)
                msg = TwistStamped()
                t0 = time.perf_counter()
                for i in range(n):
                    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(i * 1000,
                                                                            1_000_000_000)
                    msg.twist.linear.x = float(i)
                    vel_pub.publish(msg)
                    if i % 20 == 19:              # pace in bursts of 20, sleeping between
                        lag = t0 + (i + 1) / rate - time.perf_counter()
                        if lag > 0:
                            time.sleep(lag)
                achieved = n / (time.perf_counter() - t0)
                end = PoseStamped()
                end.header.stamp.sec, end.header.stamp.nanosec = divmod(
                    int((duration + 0.5) * 1e9), 1_000_000_000)
                for _ in range(50):          # until the recorder sees it and exits
                    pose_pub.publish(end)
                    try:
                        proc.wait(0.2)
                        break
                    except subprocess.TimeoutExpired:
                        pass
                try:
                    code = proc.wait(30)
                except subprocess.TimeoutExpired:
                    code = None      # still draining its queue 30 s on: not sustained
            finally:
                if proc.poll() is None:      # its whole process group (start_new_session)
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait(10)
            try:
                got = read_stamped_vectors(out / 'bench.mcap', ['/robot/velocity'])
                received = len(got['/robot/velocity'][0])
            except Exception as err:  # noqa: BLE001 - a killed run: report, do not crash
                print(f'  DDS {rate:6d} msgs/s: the recording could not be read ({err})')
                received = 0
            ok = code == 0 and received == n
            results.append((rate, achieved, n, received, ok))
            verdict = ('(no loss)' if ok
                       else '(recorder still busy 30 s after the end: killed)' if code is None
                       else '(LOSS)' if received != n else f'(recorder exit code {code})')
            print(f'  DDS {rate:6d} msgs/s requested, {achieved:8.0f} published, '
                  f'{received}/{n} recorded {verdict}', flush=True)
            if not ok:
                break
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    return results


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--rates', default='1000,2000,3000,5000')
    ap.add_argument('--seconds', type=float, default=2.0)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        lib, n = bench_library(tmp)
        print(f'library, {n} messages (pose/velocity/joint_states mix): ours '
              f"{lib['ours']:,.0f} msgs/s, baseline mcap-ros2-support writer "
              f"{lib['baseline']:,.0f} msgs/s, ratio {lib['ours'] / lib['baseline']:.1f}x")
        rates = [int(r) for r in args.rates.split(',')]
        res = bench_dds(tmp, rates, args.seconds)
        good = [r for r in res if r[4]]
        if good:
            best = max(good, key=lambda r: r[1])
            print(f'DDS: sustained {best[1]:,.0f} msgs/s into the identification recorder '
                  'with no loss (highest rate tried without loss)')
        else:
            print('DDS: loss at every rate tried')
    return 0


if __name__ == '__main__':
    sys.exit(main())
