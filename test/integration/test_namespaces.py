"""
Several robots on one domain: each cell in its own namespace, nothing crossing between them.

Two cells (``/arm1``: the proposed model, ``/arm2``: the reduced model), each an emulator, a
controller and a step experiment, run side by side in lockstep on the test's domain with
``-r __ns:=/armN`` (the README's recipe), and each produces the recording it produces alone
in the root namespace, message for message (decoded contents and stamps; not file bytes:
MCAP log and publish times of diagnostics and events are wall clock, and the CDR serializer
leaves its alignment padding uninitialised, so equal messages can differ in a padding byte).
Exact repeats are counted once:
the lockstep emulator republishes its resting state and the experiment its references on a
wall-clock timer until the run starts (the contract: each distinct stamp is answered once).
"""
import time
from pathlib import Path

from ros_harness import NodeProcess

CONFIG = Path(__file__).resolve().parents[2] / 'config'
PER_STEP = ('/robot/pose', '/robot/velocity', '/robot/joint_states', '/robot/pose_command',
            '/dob_controller/command_velocity', '/dob_controller/disturbance',
            '/dob_controller/reference_velocity')


def _cell(ns, model, out, log_dir):
    """Start one cell; returns the experiment's process."""
    remap = ['-r', f'__ns:={ns}'] if ns else []
    # long wall-clock timeouts, as the experiment scripts use: a loaded machine must not
    # turn a slow step into a HOLD (an observer reset) and so into a different run
    NodeProcess('robot_emulator', params=dict(lockstep=True, preset='realistic', seed=7,
                                              lockstep_timeout_s=5.0),
                ros_args=remap, log_dir=log_dir)
    NodeProcess('dob_controller', ros_args=[       # -p after the file: they override it
        '--params-file', str(CONFIG / f'dob_{model}.yaml'), '-p', 'reference_timeout_s:=0.0',
        '-p', 'measurement_timeout_s:=5.0'] + remap, log_dir=log_dir)
    return NodeProcess('identification', params=dict(
        experiment='step', output_dir=str(out), file_prefix=model, step_velocity=0.0393,
        step_time_s=0.5, duration_s=1.5, wait_timeout_s=120.0),
        ros_args=remap, log_dir=log_dir)


def _wait(procs, timeout=300):
    deadline = time.monotonic() + timeout
    while any(p.alive() for p in procs) and time.monotonic() < deadline:
        time.sleep(0.1)
    for p in procs:
        assert p.proc.wait(10) == 0, p.log()[-3000:]


def _messages(path):
    """
    (topic, log time, decoded message as text) of every per-step message, topic by topic.

    In the order recorded (the interleaving of topics is arrival order), an exact repeat of one
    already seen on its topic counted once.
    """
    from dob_control.recording.reader import read_messages
    seen, out = set(), []
    for m in read_messages(path, PER_STEP):
        key = (m.topic, m.log_time_ns, repr(m.message))
        if key not in seen:
            seen.add(key)
            out.append(key)
    return sorted(out, key=lambda m: PER_STEP.index(m[0]))      # stable: order per topic


def _difference(model, alone, side):
    """Where the cell's recording departs from the one alone, topic by topic (for a failure)."""
    lines = [f'{model}: the namespaced cell recorded differently from alone']
    for topic in PER_STEP:
        a = [m[1:] for m in alone if m[0] == topic]
        s = [m[1:] for m in side if m[0] == topic]
        if a == s:
            continue
        first = next((i for i, (x, y) in enumerate(zip(a, s)) if x != y), min(len(a), len(s)))
        lines.append(f'  {topic}: {len(a)} alone, {len(s)} in the cell, first difference at '
                     f'#{first}: alone {a[first] if first < len(a) else None!s:.300}; '
                     f'cell {s[first] if first < len(s) else None!s:.300}')
    return '\n'.join(lines)


def test_two_namespaced_cells_record_what_each_records_alone(tmp_path, node_log_dir):
    from ros_harness import stop_all
    alone = {}
    for model in ('proposed', 'reduced'):
        _wait([_cell('', model, tmp_path / 'alone', node_log_dir)])
        stop_all()
        alone[model] = _messages(tmp_path / 'alone' / f'{model}.mcap')
    exps = [_cell('/arm1', 'proposed', tmp_path / 'arm1', node_log_dir),
            _cell('/arm2', 'reduced', tmp_path / 'arm2', node_log_dir)]
    _wait(exps)
    side = {'proposed': _messages(tmp_path / 'arm1' / 'proposed.mcap'),
            'reduced': _messages(tmp_path / 'arm2' / 'reduced.mcap')}
    for model in ('proposed', 'reduced'):
        topics = {t for t, _, _ in alone[model]}
        assert topics == set(PER_STEP), topics
        assert len(alone[model]) > 6 * 700
        assert side[model] == alone[model], _difference(model, alone[model], side[model])
    # the two models really differ: nothing of one cell reached the other
    assert side['proposed'] != side['reduced']
