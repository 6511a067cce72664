"""
Two hosts (two network namespaces joined by a veth pair) against one host.

DDS discovery time and lockstep speed, measured in the same run.

1. Discovery: robot_emulator (lockstep) and a small lockstep client ("probe", this file
   with --probe) started at the same moment, the probe on the other host or on the same one.
   The probe reports, on the shared monotonic clock, when /robot_emulator appears in its
   graph, when its first /robot/pose arrives and when the first command/measurement exchange
   is complete (the step after its first answer); then it answers N steps (hold) and reports
   steps per second of that bare lockstep loop.
   Variants: one host; two hosts, multicast discovery (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET);
   two hosts with multicast blackholed and ROS_STATIC_PEERS=<both addresses>, with SUBNET
   and with LOCALHOST.
2. The lockstep step experiment of test/integration/test_two_hosts.py (emulator on host A,
   controller and identification on host B, against all three on one host; UDP only with 4 MB
   buffers as the test runs it, and one host also on Fast DDS's default shared memory): simulated
   steps per wall second, from identification's "step experiment: Vr" line (both nodes
   found) to its "run ends at" line.

Every variant runs REPEATS times, alternating, so both see the same machine load. Needs root
(`ip netns`); prints why and exits 0 otherwise. Run: ``python bench/bench_two_hosts.py``.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'test'))

REPEATS = 3
N_STEPS = 500


def probe_main(n_steps: int, timeout: float) -> None:
    """Inside a namespace: the lockstep client; one JSON line of monotonic times."""
    t_proc = time.monotonic()
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    rclpy.init()
    node = rclpy.create_node('bench_probe')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(PoseStamped, '/robot/pose_command', qos)
    out = {'t_proc': t_proc, 't_node': time.monotonic()}
    poses = []
    node.create_subscription(PoseStamped, '/robot/pose', poses.append, qos)
    deadline = time.monotonic() + timeout

    def stamp(m):
        return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec

    while time.monotonic() < deadline:
        names = {ns.rstrip('/') + '/' + n for n, ns in node.get_node_names_and_namespaces()}
        if 't_graph' not in out and '/robot_emulator' in names:
            out['t_graph'] = time.monotonic()
        if poses and 't_first_pose' not in out:
            out['t_first_pose'] = time.monotonic()
        if 't_first_pose' in out and 't_graph' in out and pub.get_subscription_count() > 0:
            break
        rclpy.spin_once(node, timeout_sec=0.01)
    last, answered, t_first = -1, 0, None
    while answered <= n_steps and time.monotonic() < deadline:
        if poses and stamp(poses[-1]) > last:
            msg = poses[-1]
            last = stamp(msg)
            if answered == 1:
                out['t_exchange'] = t_first = time.monotonic()
            pub.publish(msg)                     # hold: answer step k with its own pose
            answered += 1
            poses.clear()
        rclpy.spin_once(node, timeout_sec=0.05)
    if t_first is not None and answered > 1:
        out['steps_per_s'] = (answered - 1) / (time.monotonic() - t_first)
    out['answered'] = answered
    print(json.dumps(out), flush=True)
    node.destroy_node()
    rclpy.shutdown()


PROBE_VARIANTS = {
    # name: (two hosts, route, discovery range, static peers)
    'one host': (False, 'multicast', 'SUBNET', False),
    'two hosts, multicast': (True, 'multicast', 'SUBNET', False),
    'two hosts, static peers': (True, 'no-multicast', 'SUBNET', True),
    'two, LOCALHOST+peers': (True, 'no-multicast', 'LOCALHOST', True),
}
EXPERIMENTS = {
    # name: (two hosts, FASTDDS_BUILTIN_TRANSPORTS)
    'one host, DEFAULT (shm)': (False, None),
    'one host, UDPv4 4MB': (False, 'SOCKETS'),
    'two hosts, UDPv4 4MB': (True, 'SOCKETS'),
}


def probe_run(variant: str, tmp: Path) -> dict:
    import netns
    two, route, rng, static = PROBE_VARIANTS[variant]
    with netns.HostPair('bench', route=route) as pair:
        peers = f"{pair.addr['a']};{pair.addr['b']}" if static else None
        env = netns.ros_env(rng, peers)
        log_p = tmp / 'probe.log'
        emu = netns.node_cmd('robot_emulator', dict(lockstep=True, preset='linear',
                                                    lockstep_timeout_s=5.0))
        t0 = time.monotonic()
        pair.popen('a', emu, env, tmp / 'emulator.log')
        probe = pair.popen('b' if two else 'a',
                           [sys.executable, __file__, '--probe', str(N_STEPS)], env, log_p)
        netns.wait_all([probe], 45.0)
        lines = [ln for ln in log_p.read_text().splitlines() if ln.startswith('{')]
        if not lines:
            raise RuntimeError(f'{variant}: probe gave no result:\n{log_p.read_text()[-2000:]}')
        r = json.loads(lines[-1])
    return {k: (v - t0 if k.startswith('t_') else v) for k, v in r.items()}


def experiment_run(variant: str, tmp: Path) -> tuple[float, float]:
    import netns
    two, transports = EXPERIMENTS[variant]
    placement = {'robot_emulator': 'a', 'dob_controller': 'b' if two else 'a',
                 'identification': 'b' if two else 'a'}
    env = netns.ros_env('SUBNET')
    if transports:
        env['FASTDDS_BUILTIN_TRANSPORTS'] = netns.SOCKETS
    with netns.HostPair('bench') as pair:
        run = netns.step_experiment(pair, placement, tmp / f'exp-{len(os.listdir(tmp))}',
                                    env=env)
    if run.code != 0 or 'end' not in run.wall:
        raise RuntimeError(f'{variant}: step experiment failed\n{netns.log_tails(run)}')
    return run.steps_per_s(), run.ready_s()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--probe', type=int, metavar='N', help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.probe is not None:
        try:
            probe_main(args.probe, 30.0)
        except KeyboardInterrupt:     # stopped by the bench (SIGINT): no traceback
            return 130
        return 0
    import netns
    why = netns.unavailable()
    if why:
        print(f'bench_two_hosts: skipped: {why}')
        return 0
    os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
    probes = {v: [] for v in PROBE_VARIANTS}
    speeds = {v: [] for v in EXPERIMENTS}
    t_bench = time.monotonic()
    with tempfile.TemporaryDirectory(prefix='bench_two_hosts') as d:
        tmp = Path(d)
        for _ in range(REPEATS):
            for v in PROBE_VARIANTS:
                probes[v].append(probe_run(v, tmp))
            for v in EXPERIMENTS:
                speeds[v].append(experiment_run(v, tmp))

    def med(v, key):
        xs = [r[key] for r in probes[v] if key in r]
        return statistics.median(xs) if xs else float('nan')

    print(f'Discovery and the bare lockstep loop (emulator on A, probe on B or A; median of '
          f'{REPEATS}; seconds from starting both processes; default transports):')
    print(f'{"":26s} {"probe up":>9s} {"graph":>7s} {"1st pose":>9s} {"exchange":>9s} '
          f'{"steps/s":>8s}')
    for v in PROBE_VARIANTS:
        print(f'{v:26s} {med(v, "t_node"):8.2f}s {med(v, "t_graph"):6.2f}s '
              f'{med(v, "t_first_pose"):8.2f}s {med(v, "t_exchange"):8.2f}s '
              f'{med(v, "steps_per_s"):8.0f}')
    one, two = med('one host', 'steps_per_s'), med('two hosts, multicast', 'steps_per_s')
    print(f'bare loop, two hosts / one host: {two / one:.2f}')
    print(f'Step experiment (emulator | controller + identification), simulated steps per wall '
          f'second, median of {REPEATS}:')
    sp = {v: statistics.median(x[0] for x in xs) for v, xs in speeds.items()}
    for v, x in sp.items():
        each = ', '.join(f'{y[0]:.0f}' for y in speeds[v])
        ready = statistics.median(y[1] for y in speeds[v])
        print(f'  {v:26s} {x:6.0f}  ({each}); nodes found after {ready:.2f} s')
    two = sp['two hosts, UDPv4 4MB']
    print(f'two hosts / one host: {two / sp["one host, UDPv4 4MB"]:.2f} (same transports), '
          f'{two / sp["one host, DEFAULT (shm)"]:.2f} (one host on its default shared memory)')
    print(f'({time.monotonic() - t_bench:.0f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
