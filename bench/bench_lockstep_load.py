"""
Lockstep runs beside load: the same recording as on a quiet machine, with default parameters.

One reference run first (``scripts/run_step_experiments.sh -d 3 -s slow -f 7.5 -m proposed``:
robot_emulator, dob_controller, identification in step mode, every timeout at its default),
then rounds of ``--parallel`` such runs side by side (each on its own ROS domain) beside
``--busy`` busy loops, for ``--minutes`` of wall time (3 in ``make bench``). Every loaded
recording is compared with the reference message by message (test/integration/test_two_hosts.py's
``assert_same_recording``: header stamps, decoded payloads and, for the per-step topics, the
CDR bytes; the experiment metadata), and for each run are counted: the emulator's lockstep
holds (the recording's ``lockstep`` metadata) and the controller's HOLDs (``holds`` of its
recorded status).
Prints one line per run and a summary; exit 1 if any run differs or held.

    .venv/bin/python bench/bench_lockstep_load.py --minutes 10 --out /tmp/lockstep_load

Starts and stops every process it uses by its PID (the busy loops too).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / 'test'))
sys.path.insert(0, str(ROOT / 'test' / 'integration'))
RUN = 'step_slow_proposed_tau0.05_fq7.5.mcap'
DOMAINS = range(201, 233)
"""ROS domains of the runs (the test sessions lock 1..200, the scripts default to 30..179)."""


def step_run(out: Path, domain: int) -> subprocess.Popen:
    env = dict(os.environ, DOB_DOMAIN_ID=str(domain))
    env.pop('DOB_CONTROLLER_ARGS', None)
    env.pop('DOB_EMULATOR_ARGS', None)
    log = open(out.with_suffix('.log'), 'wb')
    return subprocess.Popen(
        ['sh', str(ROOT / 'scripts' / 'run_step_experiments.sh'), '-o', str(out), '-d', '3',
         '-s', 'slow', '-f', '7.5', '-m', 'proposed'], env=env, stdout=log,
        stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)


def controller_holds(path: Path) -> int | None:
    from dob_control.recording.reader import read_messages
    holds = None
    for m in read_messages(path, ['/diagnostics']):
        for st in m.message.status:
            if st.name.endswith('dob_controller: loop'):
                for kv in st.values:
                    if kv.key == 'holds':
                        holds = max(holds or 0, int(kv.value))
    return holds


def judge(reference: Path, path: Path) -> dict:
    from dob_control.experiments.run_recordings import lockstep_timeouts
    from test_two_hosts import assert_same_recording
    try:
        assert_same_recording(reference, path)
        same = 'identical'
    except AssertionError as err:
        same = 'DIFFERS: ' + ' '.join(str(err).split())[:200]
    return dict(same=same, lockstep_timeouts=lockstep_timeouts(path),
                holds=controller_holds(path))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n\n')[0])
    ap.add_argument('--minutes', type=float, default=3.0,
                    help='wall time of the loaded runs (default 3)')
    ap.add_argument('--parallel', type=int, default=2, help='runs side by side (default 2)')
    ap.add_argument('--busy', type=int, default=2, help='busy-loop processes (default 2)')
    ap.add_argument('--out', type=Path, default=ROOT / 'out' / 'bench' / 'lockstep_load',
                    help='folder for the recordings (default out/bench/lockstep_load)')
    a = ap.parse_args(argv)
    if a.minutes <= 0 or not 1 <= a.parallel <= len(DOMAINS) or a.busy < 0:
        ap.error('--minutes > 0, 1 <= --parallel <= 32, --busy >= 0')
    a.out.mkdir(parents=True, exist_ok=True)
    ref_dir = a.out / 'quiet'
    t0 = time.monotonic()
    rc = step_run(ref_dir, DOMAINS[0]).wait()
    reference = ref_dir / RUN
    if rc != 0 or not reference.exists():
        print(f'the quiet run failed (exit {rc}); see {ref_dir}.log', file=sys.stderr)
        return 1
    print(f'quiet run: {time.monotonic() - t0:.0f} s wall; {judge(reference, reference)}',
          flush=True)
    busy = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
            for _ in range(a.busy)]
    results, n = [], 0
    deadline = time.monotonic() + a.minutes * 60
    try:
        while time.monotonic() < deadline:
            t0 = time.monotonic()
            runs = []
            for i in range(a.parallel):
                n += 1
                d = a.out / f'loaded{n:03d}'
                runs.append((d, step_run(d, DOMAINS[1 + i % (len(DOMAINS) - 1)])))
            for d, p in runs:
                rc = p.wait()
                r = (judge(reference, d / RUN) if rc == 0 and (d / RUN).exists()
                     else dict(same=f'run failed (exit {rc})', lockstep_timeouts=None,
                               holds=None))
                results.append(r)
                print(f'{d.name}: {r["same"]}; lockstep time-outs {r["lockstep_timeouts"]}, '
                      f'controller HOLDs {r["holds"]}; round {time.monotonic() - t0:.0f} s wall, '
                      f'load average {os.getloadavg()[0]:.1f}', flush=True)
    finally:
        for p in busy:
            p.kill()
            p.wait()
    same = sum(r['same'] == 'identical' for r in results)
    timeouts = sum(r['lockstep_timeouts'] or 0 for r in results)
    holds = sum(r['holds'] or 0 for r in results)
    print(f'{len(results)} loaded runs ({a.parallel} side by side, {a.busy} busy loops, '
          f'{a.minutes:g} min): {same} identical to the quiet run; lockstep time-outs '
          f'{timeouts}, controller HOLDs {holds}')
    return 0 if results and same == len(results) and not timeouts and not holds else 1


if __name__ == '__main__':
    sys.exit(main())
