"""
The slow step experiment of scripts/run_step_experiments.sh, stepped in-process.

The emulator core (`robot_emulator.emulator.Emulator`, realistic preset, seed 1, lockstep,
pose 1) and the controller core (`dob_control.controller.core.CommandIntegrator` at
config/dob_<model>.yaml, started as scripts/lib.sh starts the node) answer each other's
samples as the three nodes do over DDS in lockstep; test/integration/test_step_experiments.py
shows the DDS run gives the same samples. Used there and by bench/bench_step.py.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from dob_control.control import paper
from dob_control.controller.core import CommandIntegrator
from dob_control.controller.params import DEFAULTS, validate
from dob_control.reports.step_results import StepRun
from robot_emulator.emulator import Config, Emulator
from robot_emulator.safety import Command

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def stepped_run(model: str, fq_hz: float = 7.5, duration_s: float = 6.0, step_s: float = 2.0,
                n: int | None = None) -> StepRun:
    """
    Return the slow step run of `model` stepped in-process, as `load_run` reads a recording.

    ``fq_hz``: the Q cut-off, Hz (not for 'none'); ``duration_s``, ``step_s``: the run's end
    and the step of 0.0393 m/s along x, s of simulated time; ``n``: the number of samples
    (default: up to ``duration_s``). Times in s, velocities in m/s.
    """
    config = CONFIG / f'dob_{model}.yaml'
    values = dict(DEFAULTS, **yaml.safe_load(config.read_text())['/**']['ros__parameters'],
                  reference_timeout_s=0.0)             # as scripts/lib.sh starts it
    if model != 'none':
        values['q_cutoff_hz'] = fq_hz
    ig = CommandIntegrator(validate(values))
    emu = Emulator(Config.from_preset('realistic', seed=1, lockstep=True))
    vr = paper.STEP_SLOW_M_S
    ig.add_reference(0, [0.0, 0.0, 0.0])
    ig.add_reference(int(step_s * 1e9), [vr, 0.0, 0.0])
    out = emu.outputs()
    t, v = [], []
    while (len(t) < n) if n is not None else (out.stamp_ns <= duration_s * 1e9):
        ig.on_pose(out.position, out.orientation)
        a = ig.on_velocity(out.stamp_ns, out.velocity)
        t.append(out.stamp_ns * 1e-9)
        v.append(out.velocity[0])
        emu.submit(Command('base_link', out.stamp_ns, a.position, a.orientation))
        out = emu.advance(a.position)
    return StepRun(path=Path(f'in-process {model}'), model=model, tau_n=values.get('tau_n'),
                   q_cutoff_hz=fq_hz, step_velocity=vr, step_time_s=step_s, axis='x',
                   t=np.array(t), v=np.array(v))
