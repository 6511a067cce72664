"""
Benchmark of `dob-analyze identify` on the default data set against a per-message loop.

The data set is bags/identification/linear_* (the six poses, x axis, linear emulator); the baseline
is the obvious one, a per-message loop with mcap-ros2-support's decoder.

Both sides produce the same experiments (command and measured position per step, events);
the baseline decodes every message of the wanted topics with ``mcap_ros2.decoder`` and
builds the arrays in a Python loop, ours walks the chunks with ``struct`` and reads the
stamped 3-vectors straight from the CDR bytes (`recording.read_stamped_vectors`). The fit
and the small-gain stage are the same code for both, timed once. Best of N runs (the cores
are shared), figures in one run, ratios printed.

Usage: python bench/bench_identify.py [--repeat N] [BAG...]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from dob_control.identification import fr_estimation as fre  # noqa: E402
from dob_control.identification.pipeline import IdentifyOptions, identify  # noqa: E402

TOPICS = ['/robot/pose_command', '/robot/pose', '/identification/events']


def baseline_extract(path):
    """Experiments of ``path`` the obvious way: decode each message with mcap-ros2-support."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    cmd, meas, events, settings = {}, {}, [], {}
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for m in reader.iter_metadata():
            if m.name == 'experiment':
                settings = fre_decode(m.metadata)
        f.seek(0)
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, msg in reader.iter_decoded_messages(topics=TOPICS):
            if channel.topic == '/identification/events':
                events.append(json.loads(msg.data))
                continue
            st = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            p = msg.pose.position
            (cmd if channel.topic == '/robot/pose_command' else meas)[st] = (p.x, p.y, p.z)

    def cols(d):
        keys = np.array(sorted(d), np.int64)
        return keys, np.array([d[k] for k in keys], float)
    c, m = cols(cmd), cols(meas)
    return [fre._one_experiment(str(path), settings, ev, c, m, m, 'pose')
            for ev in events if ev.get('event') == 'excitation_start']


def fre_decode(values):
    from dob_control.recording.reader import decode_metadata_values
    return decode_metadata_values(values)


def best(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('bags', nargs='*')
    ap.add_argument('--repeat', type=int, default=3)
    args = ap.parse_args(argv)
    paths = [Path(p) for p in args.bags] or sorted((ROOT / 'bags' / 'identification')
                                                   .glob('linear_*.mcap'))
    n_msgs = 0
    from mcap.reader import make_reader
    for p in paths:
        with open(p, 'rb') as f:
            n_msgs += make_reader(f).get_summary().statistics.message_count
    size = sum(p.stat().st_size for p in paths) / 1e6
    print(f'data: {len(paths)} files, {size:.1f} MB, {n_msgs} messages')

    t_ours, ours = best(lambda: [e for p in paths for e in fre.extract_experiments(p)],
                        args.repeat)
    t_base, base = best(lambda: [e for p in paths for e in baseline_extract(p)],
                        args.repeat)
    assert len(ours) == len(base)
    for a, b in zip(ours, base):        # same experiments, sample for sample
        assert np.array_equal(a.u, b.u) and np.array_equal(a.y, b.y)
    t_all, res = best(lambda: identify(paths, IdentifyOptions()), 1)
    t_fit = t_all - t_ours
    print(f'read+extract  ours {t_ours:7.3f} s   baseline (mcap-ros2-support loop) '
          f'{t_base:7.3f} s   ratio {t_base / t_ours:5.1f}x')
    print(f'identify whole ours {t_all:7.3f} s   baseline read + same fit '
          f'{t_base + t_fit:7.3f} s   ratio {(t_base + t_fit) / t_all:5.1f}x')
    print(f'(fit + small gain {t_fit:.3f} s for {len(res.fits)} pose/axis groups; '
          f'{n_msgs / t_ours:,.0f} msgs/s read by ours, {n_msgs / t_base:,.0f} by baseline)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
