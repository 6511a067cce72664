"""Step results from synthetic recordings with known figures (no ROS graph)."""
import json
import math

import numpy as np
import pytest

from dob_control.recording.writer import Recorder
from dob_control.reports.step_results import (RunError, load_run, markdown_table, run_metrics,
                                              summarise)

T = 0.002
VR = 0.0393


def _record(path, model, v_of_t, *, tau_n=0.05, fq=7.5, duration=5.0, step_time=2.0,
            vr=VR, experiment='step', truncate=False):
    from geometry_msgs.msg import TwistStamped, Vector3Stamped
    params = dict(nominal_model=model, tau_n=tau_n, q_cutoff_hz=fq, kpn=100.0, kin=400.0,
                  mrn=2.5, brn=20.0, enabled=True)
    meta = dict(experiment=experiment, step_axis='x', step_velocity=vr, step_time_s=step_time,
                duration_s=duration, controller_parameters=params)
    rec = Recorder(path, metadata=meta)
    n = int(round(duration / T)) + 1
    for k in range(n):
        t = k * T
        ns = int(round(t * 1e9))
        for topic, cls in (('/robot/velocity', TwistStamped),
                           ('/dob_controller/command_velocity', TwistStamped)):
            m = cls()
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            m.twist.linear.x = float(v_of_t(t))
            rec.write(topic, m, ns)
            if k == 0:               # the resting state is republished with the same stamp
                rec.write(topic, m, ns)
        d = Vector3Stamped()
        d.header.stamp.sec, d.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        rec.write('/dob_controller/disturbance', d, ns)
    if truncate:
        rec.flush()                 # what a killed recorder leaves: completed chunks, no footer
        rec._stream.close()
    else:
        rec.close()
    return path


def _first_order(tau, overshoot=0.0, ripple=0.0):
    def v(t):
        if t < 2.0:
            return 0.0
        s = t - 2.0
        base = VR * (1 - math.exp(-s / tau))
        bump = overshoot * VR * math.exp(-((s - 0.1) / 0.03) ** 2)
        return base + bump + ripple * math.sin(2 * math.pi * 13 * t)
    return v


def test_metrics_match_the_synthetic_signal(tmp_path):
    tau = 0.02
    clean = run_metrics(load_run(_record(tmp_path / 'c.mcap', 'none', _first_order(tau))))
    assert clean['rise_time'] == pytest.approx(tau * math.log(9), rel=0.02)
    assert clean['overshoot_pct'] == 0.0 and clean['rms_error'] < 1e-9
    run = load_run(_record(tmp_path / 'a.mcap', 'none', _first_order(tau, ripple=0.002)))
    m = run_metrics(run)
    assert np.all(np.diff(run.t) > 0)           # the repeated resting stamp is read once
    # RMS of a sine of amplitude a is a / sqrt(2) (the exponential has died out after 1 s)
    assert m['rms_error'] == pytest.approx(0.002 / math.sqrt(2), rel=0.02)
    # the steady ripple is reported as such; the overshoot is the first peak only
    assert m['ripple_amplitude'] == pytest.approx(0.002, rel=0.02)
    assert m['settle_band_pct'] == pytest.approx(100 * 0.002 / VR, rel=0.02)
    v = run.v[run.t >= 2.0]
    i0 = int(np.flatnonzero(v >= VR)[0])
    i1 = i0 + int(np.flatnonzero(v[i0:] < 0.98 * VR)[0])
    assert m['overshoot_pct'] == pytest.approx(100 * (v[i0:i1].max() - VR) / VR, rel=1e-9)
    assert m['overshoot_pct'] < 0.9 * m['settle_band_pct']   # not the later ripple crest


@pytest.mark.parametrize('ripple', [0.0, 0.0004, 0.002])
def test_overshoot_is_the_transient_peak_and_settling_uses_the_ripple_band(tmp_path, ripple):
    m = run_metrics(load_run(_record(tmp_path / 'b.mcap', 'reduced',
                                     _first_order(0.02, overshoot=0.12, ripple=ripple))))
    assert m['overshoot_pct'] == pytest.approx(12.0 + 100 * ripple / VR, abs=1.5)
    assert m['peak_time'] == pytest.approx(0.1, abs=0.03)
    assert m['settle_band_pct'] == pytest.approx(max(2.0, 100 * ripple / VR), rel=0.02)
    # settled once the bump (gaussian, 30 ms wide at 0.1 s) has died into the band
    assert 0.1 < m['settling_time'] < 0.25


def test_a_run_into_a_limit_is_said_to_stop_and_a_whole_run_is_not(tmp_path, capsys):
    """The robot stands from 3.5 s on (2 s steady before it): named in table and warning."""
    def into_the_stop(t):
        return 0.0 if t >= 3.5 else _first_order(0.02, ripple=0.002)(t)
    stuck = run_metrics(load_run(_record(tmp_path / 'step_fast_stuck.mcap', 'proposed',
                                         into_the_stop)))
    assert stuck['stopped_at'] == pytest.approx(1.5, abs=T)
    whole = run_metrics(load_run(_record(tmp_path / 'w.mcap', 'none',
                                         _first_order(0.02, ripple=0.01))))
    assert whole['stopped_at'] is None          # ripple of a quarter of Vr is no stop
    from dob_control.cli.main import main
    assert main(['steps', str(tmp_path / 'step_fast_stuck.mcap'), '--out',
                 str(tmp_path / 'o'), '--no-plots']) == 0
    err = capsys.readouterr().err
    assert 'stopped following the reference 1.500 s after the step' in err
    assert 'stopped following' in (tmp_path / 'o' / 'steps.md').read_text()


def test_overshoot_and_ratio_and_table(tmp_path):
    a = load_run(_record(tmp_path / 'none.mcap', 'none', _first_order(0.02, ripple=0.002)))
    b = load_run(_record(tmp_path / 'red.mcap', 'reduced', _first_order(0.02, overshoot=0.3,
                                                                        ripple=0.0004)))
    c = load_run(_record(tmp_path / 'prop.mcap', 'proposed', _first_order(0.03, ripple=0.0002)))
    rows = summarise([c, b, a])
    assert [r['model'] for r in rows] == ['none', 'reduced', 'proposed']
    assert rows[1]['overshoot_pct'] == pytest.approx(30, abs=2.5)
    assert rows[2]['rms_ratio_to_none'] == pytest.approx(0.1, rel=0.05)
    assert rows[0]['q_cutoff_hz'] is None and rows[2]['tau_n'] == 0.05
    table = markdown_table(rows)
    assert 'No DOB' in table and 'Proposed (tau_n=0.05 s)' in table and 'Reduced' in table


def test_truncated_recording_is_read(tmp_path):
    run = load_run(_record(tmp_path / 't.mcap', 'none', _first_order(0.02), truncate=True))
    assert run.truncated and len(run.t) > 2000


def test_bad_inputs_are_one_line_errors(tmp_path):
    with pytest.raises(RunError, match='no such file'):
        load_run(tmp_path / 'missing.mcap')
    (tmp_path / 'junk.mcap').write_bytes(b'not an mcap file at all')
    with pytest.raises(RunError):
        load_run(tmp_path / 'junk.mcap')
    p = _record(tmp_path / 'ms.mcap', 'none', _first_order(0.02), experiment='multisine')
    with pytest.raises(RunError, match='not a step experiment'):
        load_run(p)
    short = load_run(_record(tmp_path / 's.mcap', 'none', _first_order(0.02), duration=2.45))
    with pytest.raises(RunError, match='steady-state window'):
        run_metrics(short)


def test_cli_writes_table_json_and_plots(tmp_path, capsys):
    from dob_control.cli.main import main
    paths = [str(_record(tmp_path / 'none.mcap', 'none', _first_order(0.02, ripple=0.002))),
             str(_record(tmp_path / 'red.mcap', 'reduced', _first_order(0.02, overshoot=0.3))),
             str(_record(tmp_path / 'p.mcap', 'proposed', _first_order(0.03)))]
    out = tmp_path / 'out'
    assert main(['steps', *paths, '--out', str(out), '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc['runs']) == 3 and doc['plots']
    for p in doc['plots']:
        assert (out / p.split('/')[-1]).stat().st_size > 1000
    assert (out / 'steps.md').read_text().count('|') > 20
    assert main(['steps', str(tmp_path / 'nope.mcap'), '--out', str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count('\n') == 0 and 'no such file' in err
    with pytest.raises(SystemExit) as ex:
        main(['steps', paths[0]])          # --out missing
    assert ex.value.code == 2
