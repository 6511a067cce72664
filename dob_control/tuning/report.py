"""
What `dob-analyze tune` reports about a tuning: margins, delay margin, predictions, files.

`evaluate` describes one tuning at every measured pose and axis with per-point library
functions (not the search's arrays): both small-gain readings with their worst frequency
(`robust_stability.small_gain`, on the measured lines and on the fine grid of the fits), the
delay margin of the sampled loop by bisection (`sampled_loop.delay_margin`), the predicted
step response (`sampled_loop.step_response`) with the measured runs' metric definitions
(`step_recordings.run_metrics`), the attenuation at the disturbance lines seen in the
recordings and the steady RMS error those disturbances would leave. `write_outputs` writes
``dob_tuned.yaml``, ``tune_summary.md``, ``tune.json`` and the plots.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from dob_control.common.poses import AXES
from dob_control.control import paper
from dob_control.control import sampled_loop as sl
from dob_control.control.nominal_models import TAU_N_USABLE_RANGE_S, NoDob, Proposed, QFilter
from dob_control.control.plant import freqresp
from dob_control.control.robust_stability import small_gain
from dob_control.identification import model_fit as mf
from dob_control.tuning import search as tu

STEP_VELOCITY = paper.STEP_SLOW_M_S
"""The slow step of the paper (m/s): the predicted step is scaled to it, as the runs are."""
LINE_FLOOR = 4.0
"""A disturbance line stands this many times above the median of the unexcited bins."""
STEP_DURATION_S = 4.0
"""Predicted response after the step, s (the slow runs of `run_step_experiments.sh -d 6`)."""


def build_model(prep: tu.Prepared, name: str, axis: str, tau_n=None):
    """Build the nominal model `name` as the search used it on `axis`."""
    if name == 'proposed':
        return Proposed(float(tau_n))
    if name == 'none':
        return NoDob()
    return tu.fixed_models(prep.res, axis)[name]


def _sg(r):
    return {'margin': r.margin, 'margin_db': r.margin_db, 'worst_hz': r.worst_hz}


def predicted_step(prep: tu.Prepared, key, model, fq_hz) -> dict:
    """Predicted step of `key`'s sampled loop, with the measured runs' metrics (SI units)."""
    from dob_control.reports.step_results import StepRun, run_metrics
    d = prep.data[key]
    obs = sl.sample_observer(model, QFilter(fq_hz), prep.rate_hz)
    t, v, _ = sl.step_response(d.plant0, obs, STEP_DURATION_S, STEP_VELOCITY)
    t_all = np.concatenate([np.arange(-50, 0) / prep.rate_hz, t])
    v_all = np.concatenate([np.zeros(50), v])
    run = StepRun(Path('predicted'), model.name, getattr(model, 'tau_n', None), fq_hz,
                  STEP_VELOCITY, 0.0, 'x', t_all, v_all)
    m = run_metrics(run)
    return {'t': t, 'v': v, 'metrics': {k: m.get(k) for k in
                                        ('rise_time', 'overshoot_pct', 'rms_error')}}


def disturbance_lines(prep: tu.Prepared, key, top: int = 5) -> dict:
    """
    Lines of the measured output that the excitation does not explain, and their RMS.

    Over the whole measured periods of every experiment of `key` the output spectrum on the
    bins the multisine does not excite (DC excluded) is what no linear response to the
    command can produce: disturbances, ripple and noise, referred to the measured velocity
    without a DOB. Returns the strongest local maxima above `LINE_FLOOR` times the median
    of those bins and at least 1e-6 m/s (``f_hz``, ``amplitude`` in m/s, averaged in power over the
    experiments), and ``bins`` (frequencies and one-sided powers, (m/s)^2, with the excited
    bins' share filled in proportionally) for `predicted_disturbance_rms`.
    """
    exps = [e for e in prep.res.experiments if (e.pose, e.axis) == key]
    if not exps:
        return {'lines': [], 'bins': (np.zeros(0), np.zeros(0))}
    e0 = exps[0]
    n = (len(e0.y) // e0.period_samples) * e0.period_samples
    P = n // e0.period_samples
    powers = []
    for e in exps:
        if len(e.y) < n:
            continue
        Y = np.fft.rfft(e.y[:n] - np.mean(e.y[:n]))
        powers.append(2 * np.abs(Y) ** 2 / n ** 2)
    pw = np.mean(powers, axis=0)
    f = np.fft.rfftfreq(n, 1.0 / e0.rate_hz)
    excited = np.zeros(f.size, bool)
    excited[np.asarray(e0.lines) * P] = True
    excited[0] = True
    free = ~excited
    amp = np.where(free, np.sqrt(2 * pw), 0.0)     # sinusoid amplitude of each free bin
    floor = max(LINE_FLOOR * float(np.median(amp[free])), 1e-6)
    idx = [i for i in np.flatnonzero(free[:-1])[1:]
           if amp[i] > floor and amp[i] >= amp[i - 1] and amp[i] >= amp[i + 1]]
    idx = sorted(idx, key=lambda i: -amp[i])[:top]
    band = (f >= f[np.asarray(e0.lines) * P].min()) & (f <= f[np.asarray(e0.lines) * P].max())
    weight = np.where(band, P / max(P - 1, 1), 1.0)
    return {'lines': [{'f_hz': float(f[i]), 'amplitude': float(amp[i])} for i in sorted(idx)],
            'bins': (f[free], pw[free] * weight[free])}


def predicted_disturbance_rms(prep, key, model, fq_hz, bins) -> float:
    """RMS (m/s) of the recorded disturbance bins through the sampled loop's attenuation."""
    f, pw = bins
    if f.size == 0:
        return float('nan')
    d = prep.data[key]
    if model.name == 'none':
        return float(np.sqrt(pw.sum()))
    obs = sl.sample_observer(model, QFilter(fq_hz), prep.rate_hz)
    P = mf.discrete_response(d.own_tf, f, prep.rate_hz, d.own_delay_s, 0, 'velocity')
    S = sl.sensitivity(P, obs, f, prep.rate_hz)
    return float(np.sqrt(np.sum(np.abs(S) ** 2 * pw)))


def evaluate(prep: tu.Prepared, name: str, fq_hz: float, tau_n=None, label: str = '',
             dist: dict | None = None) -> dict:
    """Everything the summary says about one tuning, per key (see the module docstring)."""
    res = prep.res
    q = QFilter(fq_hz)
    per = {}
    for key in prep.keys:
        d = prep.data[key]
        model = build_model(prep, name, key[1], tau_n)
        ref_fit = res.fits[d.ref]
        ref_plant = tu.fit_plant(ref_fit)
        r = res.responses[key]
        sampled = mf.model_response(ref_fit, r.f_hz, res.sampling)
        R_ref = freqresp(ref_plant.inner_loop(), r.f_hz)
        lines = small_gain(ref_plant, model, q, r.H * R_ref / sampled, r.f_hz)
        entry = {'lines': {k: _sg(v) for k, v in lines.items()}, 'fine': None}
        if key != d.ref:
            f = prep.f_fine
            own = tu.fit_plant(res.fits[key])
            fine = small_gain(ref_plant, model, q,
                              own.freqresp(f) / np.exp(-2j * np.pi * f * ref_plant.delay_s), f)
            entry['fine'] = {k: _sg(v) for k, v in fine.items()}
        for reading in ('spec', 'loop'):
            vals = [entry['lines'][reading]] + ([entry['fine'][reading]] if entry['fine']
                                                else [])
            entry[reading] = min(v['margin'] for v in vals)
        obs = sl.sample_observer(model, q, prep.rate_hz)
        entry['stable'] = bool(sl.is_stable(d.own_tf, prep.rate_hz, d.own_delay_s, obs))
        entry['delay_margin_s'] = sl.delay_margin(d.own_tf, prep.rate_hz, d.own_delay_s, obs)
        S = sl.sensitivity(d.P_band, obs, prep.f_band, prep.rate_hz)
        entry['atten_db'] = float(np.mean(20 * np.log10(np.abs(S))))
        step = predicted_step(prep, key, model, fq_hz)
        entry['step'] = step['metrics']
        entry['_step'] = (step['t'], step['v'])
        dk = (dist or {}).get(key)
        if dk:
            lines_d = []
            for ln in dk['lines']:
                P = mf.discrete_response(d.own_tf, [ln['f_hz']], prep.rate_hz, d.own_delay_s,
                                         0, 'velocity')
                s = sl.sensitivity(P, obs, [ln['f_hz']], prep.rate_hz)
                lines_d.append(dict(ln, atten_db=float(20 * np.log10(np.abs(s[0])))))
            entry['disturbance_lines'] = lines_d
            entry['disturbance_rms'] = predicted_disturbance_rms(prep, key, model, fq_hz,
                                                                 dk['bins'])
        per[key] = entry
    keys = list(per)
    worst = min(keys, key=lambda k: min(per[k]['spec'], per[k]['loop']))
    w = per[worst]
    reading = 'spec' if w['spec'] <= w['loop'] else 'loop'
    where = [v for v in (w['lines'], w['fine']) if v]
    worst_hz = min(where, key=lambda v: v[reading]['margin'])[reading]['worst_hz']
    dm_key = min(keys, key=lambda k: per[k]['delay_margin_s'])
    return {'label': label, 'model': name, 'tau_n': None if tau_n is None else float(tau_n),
            'fq_hz': float(fq_hz), 'per_key': per,
            'margin': min(min(e['spec'], e['loop']) for e in per.values()),
            'margin_spec': min(e['spec'] for e in per.values()),
            'margin_loop': min(e['loop'] for e in per.values()),
            'limiting': {'pose': worst[0], 'axis': worst[1], 'reading': reading,
                         'worst_hz': worst_hz},
            'delay_margin_s': per[dm_key]['delay_margin_s'],
            'delay_margin_at': f'{dm_key[0]} {dm_key[1]}',
            'stable': all(e['stable'] for e in per.values()),
            'worst_atten_db': max(e['atten_db'] for e in per.values())}


# ---------------------------------------------------------------------------------------------
# files
# ---------------------------------------------------------------------------------------------

def tuned_yaml(chosen: dict, prep: tu.Prepared) -> str:
    """Write a `dob_controller` parameter file keyed ``/**`` (any node name and namespace)."""
    o = prep.opts
    lines = ['# dob_controller tuned by dob-analyze tune from '
             f'{len(prep.res.files)} identification recording(s)',
             f"# (poses and axes: {', '.join(f'{p} {a}' for p, a in prep.keys)}); "
             f'small-gain margin >= {o.margin:g} (both readings),',
             f"# extra delay tolerated {chosen['delay_margin_s'] * 1e3:.2f} ms "
             f'(required >= {o.min_delay_margin_s * 1e3:g} ms).',
             '# Usage: dob_controller --ros-args --params-file dob_tuned.yaml',
             '/**:',
             '  ros__parameters:',
             f"    nominal_model: {chosen['model']}",
             f"    q_cutoff_hz: {chosen['fq_hz']:.6g}"]
    if chosen['model'] == 'proposed':
        lines.append(f"    tau_n: {chosen['tau_n']:.6g}")
    else:
        axis = prep.keys[0][1]
        m = tu.fixed_models(prep.res, axis)[chosen['model']]
        if chosen['model'] == 'reduced':
            lines += [f'    kpn: {float(m.kpn)!r}', f'    kin: {float(m.kin)!r}',
                      f'    mrn: {float(m.Mrn)!r}', f'    brn: {float(m.Brn)!r}']
        else:
            d = m.dynamics
            lines += [f'    full_kp: {float(m.pi.kp)!r}', f'    full_ki: {float(m.pi.ki)!r}',
                      f'    full_m1: {float(d.M1)!r}', f'    full_b1: {float(d.B1)!r}',
                      f'    full_m2: {float(d.M2)!r}', f'    full_b2: {float(d.B2)!r}',
                      f'    full_k: {float(d.k)!r}']
    lines.append(f'    rate_hz: {prep.rate_hz!r}')
    return '\n'.join(lines) + '\n'


def yaml_parameters(chosen: dict, prep: tu.Prepared) -> dict:
    """Return the values of `tuned_yaml` as a dict (for `controller_params.validate`)."""
    import yaml
    return yaml.safe_load(tuned_yaml(chosen, prep))['/**']['ros__parameters']


def _json_entry(ev: dict) -> dict:
    out = {k: v for k, v in ev.items() if k != 'per_key'}
    out['per_pose_axis'] = {f'{k[0]} {k[1]}': {kk: vv for kk, vv in e.items()
                                               if not kk.startswith('_')}
                            for k, e in ev['per_key'].items()}
    return out


def to_json(prep, grid, chosen, paper, plots) -> dict:
    o = prep.opts
    return {'model': grid.model, 'margin_required': o.margin,
            'max_overshoot_pct': o.max_overshoot_pct,
            'min_delay_margin_s': o.min_delay_margin_s, 'band_hz': list(o.band_hz),
            'grid': {'tau_n_s': [float(grid.tau.min()), float(grid.tau.max()),
                                 int(grid.tau.size)],
                     'fq_hz': [float(grid.fq.min()), float(grid.fq.max()), int(grid.fq.size)],
                     'admissible_points': int(grid.admissible.sum())},
            'poses_axes': [f'{p} {a}' for p, a in prep.keys],
            'chosen': _json_entry(chosen) if chosen else None,
            'paper': [_json_entry(p) for p in paper],
            'files': prep.res.files, 'plots': plots}


def coverage_notes(prep: tu.Prepared) -> list[str]:
    """Say what a tuning from these recordings does not cover (one pose, one axis, ...)."""
    poses = sorted({k[0] for k in prep.keys})
    axes = sorted({k[1] for k in prep.keys})
    notes = []
    if len(poses) == 1:
        notes.append(f"Only {poses[0]} was measured: the uncertainty Delta is that pose's "
                     'misfit and noise against its own fit, not the change of the dynamics '
                     'with the posture. The margins say nothing about other poses, where the '
                     'anti-resonance and resonance move (reference §1.2); record several '
                     'poses (scripts/record_identification.sh) before using this tuning '
                     'elsewhere.')
    missing = [a for a in AXES if a not in axes]
    if missing:
        notes.append(f"Axis {', '.join(missing)} not measured: the tuning is checked on "
                     f"{', '.join(axes)} only, yet dob_tuned.yaml applies it to every axis "
                     '(axes: [true, true, true] by default).')
    presets = {e.settings.get('emulator_preset') for e in prep.res.experiments}
    if presets == {'linear'}:
        notes.append('Recorded on the linear emulator: no friction, cogging or noise, so the '
                     'disturbance lines and the predicted steady error are empty.')
    return notes


def summary_markdown(prep, grid, chosen, paper, plots, dist) -> str:
    o = prep.opts
    L = ['# DOB tuning summary', '',
         f'{len(prep.res.experiments)} multisine experiments, '
         f"{len(prep.keys)} pose/axis: {', '.join(f'{p} {a}' for p, a in prep.keys)}; "
         f'model `{grid.model}`; required small-gain margin {o.margin:g} '
         f'({20 * math.log10(o.margin):.1f} dB) in both readings at every pose and axis, and '
         f'{o.min_delay_margin_s * 1e3:g} ms of extra delay tolerated; predicted step '
         f'overshoot at most {o.max_overshoot_pct:g} %.', '']
    notes = coverage_notes(prep)
    if notes:
        L += ['## What this tuning does not cover', ''] + [f'- {n}' for n in notes] + ['']
    if chosen is None:
        L += ['**No admissible tuning on the grid.** Lower `--margin` or '
              '`--min-delay-margin`, allow more `--max-overshoot`, or measure the robot '
              'again.', '']
        return '\n'.join(L)
    lim = chosen['limiting']
    reading_txt = ('reference §2.2 reading |G| < |Delta^-1|' if lim['reading'] == 'spec'
                   else 'loop reading |G Q Pn^-1| < |Delta^-1|')
    tau_txt = (f"tau_n = {chosen['tau_n']:.4g} s, " if chosen['tau_n'] is not None else '')
    L += ['## Chosen tuning', '',
          f"**{chosen['model']}: {tau_txt}fQ = {chosen['fq_hz']:.3g} Hz** "
          f'(`dob_tuned.yaml`). Of {grid.admissible.size} grid points '
          f'{int(grid.admissible.sum())} are admissible; this one has the most attenuation '
          f'(worst pose mean of 20 log10 |S| over {o.band_hz[0]:g}..{o.band_hz[1]:g} Hz: '
          f"{chosen['worst_atten_db']:.2f} dB).", '',
          f"Limited by **{lim['pose']} {lim['axis']}**, "
          f'{reading_txt}'
          f" at {lim['worst_hz']:.3g} Hz: margin {chosen['margin']:.3g} "
          f"({20 * math.log10(chosen['margin']):.2f} dB). Extra delay tolerated "
          f"{chosen['delay_margin_s'] * 1e3:.2f} ms (sampled loop, smallest at "
          f"{chosen['delay_margin_at']}).", '']
    if chosen['model'] == 'proposed':
        lo, hi = TAU_N_USABLE_RANGE_S
        inside = lo <= chosen['tau_n'] <= hi
        L += [f"tau_n {'lies inside' if inside else 'lies outside'} the method's usable "
              f'range {lo:g}..{hi:g} s (reference §2); the range is a guideline for the '
              "model's bandwidth, the search checks the margins directly.", '']
    L += ['## Margins per pose and axis', '',
          '| tuning | pose axis | §2.2 reading | loop reading | stable | extra delay [ms] | '
          'attenuation [dB] |', '|---|---|---|---|---|---|---|']
    for ev in [chosen] + paper:
        for k, e in ev['per_key'].items():
            L.append(f"| {ev['label']} | {k[0]} {k[1]} | {e['spec']:.3g} | {e['loop']:.3g} | "
                     f"{'yes' if e['stable'] else 'NO'} | {e['delay_margin_s'] * 1e3:.2f} | "
                     f"{e['atten_db']:.2f} |")
    L += ['', 'Margins are `min |Delta^-1| / |loop gain|` over the measured lines and, for poses '
          'other than the reference, over a fine grid of the fitted models up to the Nyquist '
          'frequency; > 1 holds.', '',
          f'## Predicted step ({STEP_VELOCITY:g} m/s, reference pose)', '',
          '| tuning | rise [ms] | overshoot [%] | steady RMS error [mm/s] | '
          'with recorded disturbances [mm/s] |', '|---|---|---|---|---|']
    for ev in [chosen] + paper:
        ref = prep.data[prep.keys[0]].ref
        e = ev['per_key'][ref]
        s = e['step']
        dr = e.get('disturbance_rms', float('nan'))
        L.append(f"| {ev['label']} | {s['rise_time'] * 1e3:.1f} | {s['overshoot_pct']:.2f} | "
                 f"{s['rms_error'] * 1e3:.4f} | {dr * 1e3:.3f} |")
    L += ['', 'Same definitions as the measured runs (`step_recordings.run_metrics`: overshoot in '
          'the first 0.4 s, steady RMS from 0.4 s after the step). The last column passes the '
          "recordings' unexplained output (disturbances, ripple, noise, at the recordings' "
          'drift speed) through the predicted attenuation.', '',
          '## Disturbances seen in the recordings', '']
    any_line = False
    for key in prep.keys:
        lines = (dist.get(key) or {}).get('lines') or []
        if not lines:
            continue
        any_line = True
        L += [f'{key[0]} {key[1]}:', '', '| f [Hz] | amplitude [mm/s] | ' +
              ' | '.join(f"{ev['label']} [dB]" for ev in [chosen] + paper) + ' |',
              '|---|---|' + '---|' * (1 + len(paper))]
        for i, ln in enumerate(lines):
            att = [ev['per_key'][key]['disturbance_lines'][i]['atten_db']
                   for ev in [chosen] + paper]
            L.append(f"| {ln['f_hz']:.3g} | {ln['amplitude'] * 1e3:.4f} | " +
                     ' | '.join(f'{a:.1f}' for a in att) + ' |')
        L.append('')
    if not any_line:
        L += ['None above the noise floor of the unexcited bins.', '']
    L += ['## Plots', ''] + [f'- `{Path(p).name}`' for p in plots.values()] + ['']
    return '\n'.join(L)


def shortfalls(ev: dict, opts: tu.TuneOptions) -> list[str]:
    """List what keeps an evaluated tuning from being admissible (empty: it is), one each."""
    out = []
    if ev['margin'] < opts.margin:
        out.append(f"margin {ev['margin']:.3g} < {opts.margin:g}")
    if not ev['stable']:
        out.append('unstable')
    elif ev['delay_margin_s'] < opts.min_delay_margin_s:
        out.append(f"extra delay {ev['delay_margin_s'] * 1e3:.2f} ms < "
                   f'{opts.min_delay_margin_s * 1e3:g} ms')
    over = max(e['step']['overshoot_pct'] for e in ev['per_key'].values())
    if over > opts.max_overshoot_pct:
        out.append(f'overshoot {over:.2f} % > {opts.max_overshoot_pct:g} %')
    return out


def plot_label(ev: dict, opts: tu.TuneOptions | None = None) -> str:
    """
    Legend text of an evaluated tuning: its source, setting and, with `opts`, its shortfalls.

    'chosen: proposed, τn = 0.039 s, fQ = 6.51 Hz'; a tuning that is not admissible under
    `opts` says why: '..., not admissible: margin 1.35 < 2' (`shortfalls`).
    """
    from dob_control.reports import plot_style as ps
    source = ev['label'].split(' (')[0]
    text = (f"{source}: {ps.model_label(ev['model'], ev['tau_n'])}, "
            f"fQ = {ps.fq_text(ev['fq_hz'])} Hz")
    short = shortfalls(ev, opts) if opts is not None else []
    if short:
        text += ', not admissible: ' + ', '.join(short)
    return text


def isolated_dips(m_db: np.ndarray, depth_db: float = 3.0) -> np.ndarray:
    """
    Grid points whose margin (dB) lies more than `depth_db` below most of their neighbours.

    On the margin map these are the dark specks: a narrow resonance of the loop (a peak of
    ``|G|`` a fraction of a hertz wide) that the frequency grid of the check samples at
    these (tau_n, fQ) only; next to them the same peak falls between grid frequencies and
    reads higher. "Most": below the median of the (up to eight) neighbours, so two specks
    side by side are both found. Returns a boolean array of the shape of `m_db`.
    """
    m = np.asarray(m_db, float)
    pad = np.pad(m, 1, mode='constant', constant_values=np.nan)
    nb = np.stack([pad[1 + di:1 + di + m.shape[0], 1 + dj:1 + dj + m.shape[1]]
                   for di in (-1, 0, 1) for dj in (-1, 0, 1) if (di, dj) != (0, 0)])
    with np.errstate(invalid='ignore'):
        typical = np.nanmedian(np.where(np.isfinite(nb), nb, np.nan), axis=0)
    return np.isfinite(m) & np.isfinite(typical) & (m < typical - depth_db)


def write_plots(prep, grid, chosen, paper, out_dir: Path) -> dict:
    """
    Write ``tune_margin_map.png``, ``tune_step.png`` and ``tune_attenuation.png``; name -> path.

    Drawn in the project's style (`plot_style`). The margin map shades the admissible
    points and marks the isolated dips of the margin (`isolated_dips`) with what they are;
    the step and attenuation plots name each tuning with its setting and say which ones
    fall short of the required margin; the attenuation plot marks the disturbance lines of
    the recordings where there are some and says so where there are none.
    """
    from dob_control.reports import plot_style as ps
    plots = {}
    required = prep.opts.margin
    margin_db = 20 * math.log10(required)

    def path(name):
        p = out_dir / f'tune_{name}.png'
        plots[name] = str(p)
        return p

    with ps.figure(path('margin_map'), (8.5, 5.8)) as (fig, ax):
        m_db = 20 * np.log10(np.maximum(grid.margin, 1e-6))
        if grid.model == 'proposed':
            tau_ms = grid.tau * 1e3
            pc = ax.pcolormesh(grid.fq, tau_ms, np.clip(m_db, -20, 40), shading='nearest',
                               cmap='viridis')
            fig.colorbar(pc, ax=ax, label='small-gain margin, worst pose and reading (dB)')
            if grid.admissible.any():
                ax.contourf(grid.fq, tau_ms, grid.admissible.astype(float), levels=[0.5, 1.5],
                            colors=[(1, 1, 1, 0.3)], hatches=['//'])
            ax.fill([], [], facecolor=(1, 1, 1, 0.3), hatch='//', edgecolor='0.2',
                    label='admissible: every margin, delay margin and overshoot met')
            ax.contour(grid.fq, tau_ms, m_db, levels=[margin_db], colors='w',
                       linewidths=1.5)
            ax.plot([], [], color='w', lw=1.5, label=f'margin {required:g} '
                    f'({margin_db:.1f} dB)')
            ax.contour(grid.fq, tau_ms, grid.admissible.astype(float), levels=[0.5],
                       colors=ps.OKABE_ITO[6], linewidths=1, linestyles='--')
            ax.plot([], [], color=ps.OKABE_ITO[6], lw=1, ls='--',
                    label='edge of the admissible region')
            lo, hi = TAU_N_USABLE_RANGE_S
            ax.axhspan(lo * 1e3, hi * 1e3, color='w', alpha=0.12, lw=0,
                       label='usable $\\tau_n$ (reference §2)')
            dips = isolated_dips(m_db)
            if dips.any():
                ii, jj = np.nonzero(dips)
                ax.plot(grid.fq[jj], tau_ms[ii], ls='none', marker='s', ms=7, mfc='none',
                        mec=ps.OKABE_ITO[1], mew=1.0,
                        label=f'{dips.sum()} isolated dips: a narrow loop resonance that the '
                        'frequency grid of the check hits here only'
                        + ('' if (grid.admissible & _near(dips)).any()
                           else ', no dip next to an admissible point'))
            if chosen:
                ax.plot(chosen['fq_hz'], chosen['tau_n'] * 1e3, '*', color=ps.OKABE_ITO[6],
                        mec='k', ms=16, ls='none', label=plot_label(chosen))
            for p, mk in zip(paper, ('s', 'D')):
                ax.plot(p['fq_hz'], p['tau_n'] * 1e3, mk, color='w', mec='k', ms=9,
                        ls='none', label=plot_label(p, prep.opts))
            ax.set_xscale('log')
            ax.set_ylabel('$\\tau_n$ (ms)')
            ax.set_title(f'small-gain margin over ($\\tau_n$, fQ), {grid.admissible.sum()} '
                         f'of {grid.admissible.size} points admissible')
            ps.legend(ax, loc='lower left', fontsize=6.5)
        else:
            ax.semilogx(grid.fq, m_db[0], color='k', label=f'{grid.model}: margin')
            ax.axhline(margin_db, color=ps.OKABE_ITO[6], ls='--',
                       label=f'required margin {required:g}')
            ok = grid.admissible[0]
            ax.fill_between(grid.fq, 0, 1, where=ok, transform=ax.get_xaxis_transform(),
                            color=ps.OKABE_ITO[3], alpha=ps.BAND_ALPHA, lw=0,
                            label='admissible fQ')
            if chosen:
                ax.plot(chosen['fq_hz'], 20 * math.log10(chosen['margin']), '*',
                        color=ps.OKABE_ITO[6], ms=14, ls='none', label=plot_label(chosen))
            ax.set_ylabel('small-gain margin (dB)')
            ax.set_title(f'small-gain margin over fQ, {grid.model} model')
            ps.legend(ax, loc='lower left')
        ax.set_xlabel('fQ (Hz)')

    if chosen:
        ref = prep.data[prep.keys[0]].ref
        evs = [chosen] + paper
        styles = [dict(color=ps.OKABE_ITO[6], ls='-'), dict(color=ps.OKABE_ITO[5], ls='--'),
                  dict(color=ps.OKABE_ITO[1], ls='-.')]
        with ps.figure(path('step'), (8, 5)) as (fig, ax):
            for ev, st in zip(evs, styles):
                t, v = ev['per_key'][ref]['_step']
                ax.plot(t, v / STEP_VELOCITY, lw=1.4, label=plot_label(ev, prep.opts), **st)
            none = predicted_step(prep, ref, NoDob(), 1.0)
            ax.plot(none['t'], none['v'] / STEP_VELOCITY, lw=1.0, label='No DOB',
                    **ps.model_style('none'))
            ax.set_xlim(0, 0.6)
            ax.set_xlabel('time after the step (s)')
            ax.set_ylabel('V / Vr (-)')
            ax.set_title(f'predicted step, sampled loop at {ref[0]} {ref[1]}')
            ps.legend(ax, loc='lower right')

        with ps.figure(path('attenuation'), (8, 5)) as (fig, ax):
            f = np.geomspace(0.1, 0.99 * prep.rate_hz / 2, 800)
            d = prep.data[ref]
            P = mf.discrete_response(d.own_tf, f, prep.rate_hz, d.own_delay_s, 0, 'velocity')
            n_lines = 0
            for ev, st in zip(evs, styles):
                model = build_model(prep, ev['model'], ref[1], ev['tau_n'])
                obs = sl.sample_observer(model, QFilter(ev['fq_hz']), prep.rate_hz)
                S = sl.sensitivity(P, obs, f, prep.rate_hz)
                ax.semilogx(f, 20 * np.log10(np.abs(S)), lw=1.4,
                            label=plot_label(ev, prep.opts), **st)
                lines = ev['per_key'][ref].get('disturbance_lines', [])
                if lines:
                    ax.plot([ln['f_hz'] for ln in lines], [ln['atten_db'] for ln in lines],
                            ls='none', marker='o', ms=5, color=st['color'],
                            label='_lines' if n_lines else
                            'disturbance lines in the recordings (at their frequency)')
                    n_lines += len(lines)
            ax.axvspan(*prep.opts.band_hz, color=ps.OKABE_ITO[3], alpha=0.12, lw=0,
                       label=f'objective band {prep.opts.band_hz[0]:g}-'
                       f'{prep.opts.band_hz[1]:g} Hz')
            ax.axhline(0, color=ps.GREY, lw=0.8)
            ax.set_xlabel('frequency (Hz)')
            ax.set_ylabel('|S| = with DOB / without (dB)')
            better = [ev for ev in paper if ev['worst_atten_db'] < chosen['worst_atten_db']
                      and shortfalls(ev, prep.opts)]
            ax.set_title(f'predicted disturbance attenuation at {ref[0]} {ref[1]}'
                         + ('' if n_lines else '; no disturbance lines in the recordings')
                         + ('\nthe settings that attenuate more than the chosen one are not '
                            'admissible (legend: why)' if better else ''))
            ax.grid(True, which='both', alpha=0.3)
            ps.legend(ax, loc='lower right')
    return plots


def _near(mask: np.ndarray) -> np.ndarray:
    """`mask` grown by one grid point in every direction."""
    pad = np.pad(mask, 1)
    return np.any([pad[1 + di:1 + di + mask.shape[0], 1 + dj:1 + dj + mask.shape[1]]
                   for di in (-1, 0, 1) for dj in (-1, 0, 1)], axis=0)


def run(res, opts: tu.TuneOptions, progress=None) -> dict:
    """Search, evaluate the chosen point and the paper's settings; no files."""
    say = progress or (lambda msg: None)
    prep = tu.prepare(res, opts)
    grid = tu.search(prep, progress=say)
    dist = {key: disturbance_lines(prep, key) for key in prep.keys}
    b = grid.best_index()
    chosen = None
    if b is not None:
        say('evaluating the chosen tuning')
        tau = grid.tau[b[0]] if grid.model == 'proposed' else None
        chosen = evaluate(prep, grid.model, grid.fq[b[1]], tau, 'chosen', dist)
    say("evaluating the paper's settings")
    paper = [evaluate(prep, 'proposed', p['fq_hz'], p['tau_n'],
                      f"{label} (tau_n {p['tau_n']:g}, fQ {p['fq_hz']:g})", dist)
             for label, p in tu.PAPER_SETTINGS.items()]
    return {'prep': prep, 'grid': grid, 'chosen': chosen, 'paper': paper, 'dist': dist}


def write_outputs(result: dict, out_dir: Path) -> dict:
    """Write the yaml (when a tuning was found), the plots, the summary and tune.json."""
    import json
    out_dir.mkdir(parents=True, exist_ok=True)
    prep, grid, chosen, paper = (result[k] for k in ('prep', 'grid', 'chosen', 'paper'))
    plots = write_plots(prep, grid, chosen, paper, out_dir)
    if chosen:
        (out_dir / 'dob_tuned.yaml').write_text(tuned_yaml(chosen, prep), encoding='utf-8')
    (out_dir / 'tune_summary.md').write_text(
        summary_markdown(prep, grid, chosen, paper, plots, result['dist']), encoding='utf-8')
    js = to_json(prep, grid, chosen, paper, plots)
    (out_dir / 'tune.json').write_text(json.dumps(js, indent=1, default=_plain))
    return js


def _plain(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, tuple):
        return list(x)
    raise TypeError(type(x))
