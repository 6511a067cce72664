"""
Closed-loop step experiments over real DDS, run by the same script CI and users run.

`scripts/run_step_experiments.sh` starts robot_emulator (lockstep), dob_controller and
identification (step mode) as separate processes and records MCAP; these tests read the
recordings with `dob_control.reports.step_results` (short runs: 3 and 6 s of simulated time).
"""
import os
import subprocess
from pathlib import Path

import numpy as np

from dob_control.reports.step_results import load_run, summarise
from stepped_cell import stepped_run

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / 'scripts' / 'run_step_experiments.sh'
VR = 0.0393


def _run_script(out, *args, **env):
    e = dict(os.environ, DOB_DOMAIN_ID=os.environ['ROS_DOMAIN_ID'], **env)
    proc = subprocess.run(['sh', str(SCRIPT), '-o', str(out), *args], env=e, cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def test_linear_emulator_and_controller_reproduce_the_exact_delay_theory(tmp_path):
    """
    Controller check independent of the realistic effects.

    On the linear preset the recorded step response is the docs/reference.md §2.1 loop G with the
    exact 3 ms delay.
    """
    from dob_control.control.closed_loop import step_response
    from dob_control.control.nominal_models import Proposed, QFilter
    from dob_control.control.plant import RobotPlant
    _run_script(tmp_path, '-d', '3', '-s', 'slow', '-f', '7.5', '-m', 'proposed',
                DOB_PRESET='linear')
    run = load_run(tmp_path / 'step_slow_proposed_tau0.05_fq7.5.mcap')
    assert run.model == 'proposed' and run.tau_n == 0.05 and run.q_cutoff_hz == 7.5
    sr = step_response(RobotPlant(), Proposed(0.05), QFilter(7.5), t_end=1.0, dt=1e-4)
    after = (run.t >= 2.0) & (run.t <= 3.0)
    theory = VR * np.interp(run.t[after] - 2.0, sr.t, sr.v)
    err = np.abs(run.v[after] - theory).max() / VR
    assert err < 0.015, err          # the discrete DOB against the continuous one
    assert np.abs(run.v[run.t < 2.0]).max() == 0.0


def test_realistic_step_comparison(tmp_path):
    """
    The three models' slow step on the realistic emulator: what the controller is responsible for.

    The proposed model runs over DDS (the script, three nodes in lockstep) and gives the same
    samples as stepped in-process (test/stepped_cell.py): the lockstep DDS run is
    deterministic and adds nothing, so No DOB and the reduced model are compared stepped
    in-process with the same code (two cells of three nodes fewer).
    """
    _run_script(tmp_path, '-d', '6', '-s', 'slow', '-f', '7.5', '-m', 'proposed')
    files = sorted(tmp_path.glob('step_slow_*.mcap'))
    assert [f.name for f in files] == ['step_slow_proposed_tau0.05_fq7.5.mcap']
    over_dds = load_run(files[0])
    stepped = stepped_run('proposed', n=len(over_dds.t))
    np.testing.assert_array_equal(stepped.v, over_dds.v)
    np.testing.assert_allclose(stepped.t, over_dds.t, rtol=0, atol=1e-9)
    runs = [over_dds, stepped_run('none', n=len(over_dds.t)),
            stepped_run('reduced', n=len(over_dds.t))]
    rows = {r['model']: r for r in summarise(runs)}
    none, red, prop = rows['none'], rows['reduced'], rows['proposed']
    # what the controller is responsible for and what holds on this emulator:
    assert prop['rms_error'] < none['rms_error']
    assert prop['rms_error'] <= red['rms_error']
    assert prop['overshoot_pct'] < red['overshoot_pct']
    # the DOB removes the slow part of the error (what the inner PI leaves of the friction
    # change at the step, slow sway): the steady error below 2 Hz (DC included) drops >= 5x
    # (the mean alone is a few um/s for both at this pose: a ratio of two near-zeros)
    slow_none, slow_prop = (next(iter(r['error_bands'].values())) for r in (none, prop))
    assert slow_prop < 0.2 * slow_none, (none['error_bands'], prop['error_bands'])
    # not asserted: the paper's proposed/No-DOB steady RMS ratio of about 1/5 (0.34 on this
    # emulator, which is not tuned toward it: what the DOB leaves is in the position-periodic
    # gear and cogging lines near 1.0-1.2 and 3.9-5.0 Hz, which a first-order Q at fQ 7.5 Hz
    # attenuates only by |1 - Q| = f/sqrt(f^2 + fQ^2) = 0.13-0.16 and 0.46-0.55): a figure of
    # bench/bench_step.py, computed from these same samples in-process
