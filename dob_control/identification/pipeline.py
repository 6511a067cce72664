"""
Offline identification (docs/reference.md §3).

Recordings -> responses -> fits -> robust stability -> plots and a Markdown summary. ROS-free
(reads MCAP through `dob_control.recording`). The CLI verb `dob-analyze identify` is a thin
wrapper.

Steps
-----
1. `fr_estimation.load_recordings`: every multisine excitation of every file (one emulator
   preset, refused from the metadata before any data are read otherwise); the response
   from command velocity to measured velocity over the whole measured periods, with its
   period-to-period noise; averaged per (pose, axis).
2. `model_fit.fit_two_mass` per (pose, axis) with ``kp``, ``ki`` given: ``delay_s, M1, B1,
   M2, B2, k``; `model_fit.fit_reduced`: ``Mrn, Brn`` below ``reduced_band_hz``;
   ``tau_n = Brn / ki``.
3. Robust stability (§2.2) against the fit of the reference pose (``reference_pose``: pose 1,
   or the first recorded pose without pose 1; "pose-1" below) of the same axis as the nominal
   ``R``:
   ``Delta^-1 = R1 / (P - R1)`` per pose, computed between the *sampled* responses (the
   measured one and the pose-1 fit sampled the same way), which removes the hold and the delay
   from the comparison; the check itself is `robust_stability.small_gain` for each nominal
   model (none, full = the pose-1 fit, reduced = the fitted Mrn/Brn, proposed = ``tau_n``) with
   ``Q`` at ``fq_hz``, over the measured lines. Both readings are reported: the reference's
   (§2.2) ``|G| < |Delta^-1|`` and the loop the uncertainty sees, ``|G Q/Pn| < |Delta^-1|``.
4. The usable ``tau_n`` range: the reference's rule (§2) (the cut-off ``1/(2 pi tau_n)`` between
   5.3 and 9.8 Hz, i.e. 0.0163..0.0300 s) and, from the data, the ``tau_n`` for which the proposed
   model passes the small-gain check at every measured pose and axis.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from dob_control.control import paper
from dob_control.control.nominal_models import (TAU_N_USABLE_RANGE_S, FullOrder, NoDob, Proposed,
                                                QFilter, Reduced)
from dob_control.control.plant import RobotPlant, freqresp
from dob_control.control.robust_stability import inverse_multiplicative_uncertainty, small_gain
from dob_control.identification import fr_estimation as fre
from dob_control.identification import model_fit as mf


@dataclass
class IdentifyOptions:
    kp: float = paper.INNER_KP_NS_M
    ki: float = paper.INNER_KI_N_M
    output: str = 'pose'
    latency_samples: int = 0
    reduced_band_hz: float = 5.0
    fq_hz: float = paper.SMALL_GAIN_FQ_HZ
    tau_n: float = paper.TAU_N_S
    reference_pose: str | None = None
    """The pose whose fit is the nominal R; None: pose1 if recorded, else the first recorded."""


@dataclass
class IdentifyResult:
    options: IdentifyOptions
    files: list
    experiments: list
    responses: dict                     # (pose, axis) -> FrequencyResponse (mean)
    per_experiment: dict                # (pose, axis) -> [FrequencyResponse]
    fits: dict                          # (pose, axis) -> TwoMassFit
    reduced: dict                       # (pose, axis) -> ReducedFit
    sampling: mf.SamplingModel
    small_gain: dict = field(default_factory=dict)   # (pose, axis) -> {model: {...}}
    delta_inv: dict = field(default_factory=dict)    # (pose, axis) -> complex array
    gains: dict = field(default_factory=dict)        # axis -> {model: (|G|, |T|)}
    tau_n_feasible: tuple | None = None
    main_key: tuple | None = None

    def main_fit(self) -> dict:
        fit = self.fits[self.main_key]
        red = self.reduced[self.main_key]
        return {'kp': fit.kp, 'ki': fit.ki, 'delay_s': fit.delay_s, 'M1': fit.M1,
                'B1': fit.B1, 'M2': fit.M2, 'B2': fit.B2, 'k': fit.k, 'Mrn': red.Mrn,
                'Brn': red.Brn, 'tau_n': red.tau_n}


def _pose_sort_key(pose: str):
    digits = ''.join(ch for ch in pose if ch.isdigit())
    return (int(digits) if digits else 99, pose)


def identify(paths, opts: IdentifyOptions = IdentifyOptions(), progress=None) -> IdentifyResult:
    """Run steps 1-4 of the module docstring on the recordings ``paths``."""
    say = progress or (lambda msg: None)
    exps = fre.load_recordings(paths, opts.output,
                               progress=lambda i, n, p: say(f'reading {i + 1}/{n}: {p}'))
    if not exps:
        raise ValueError('no multisine excitation found in the recordings')
    rates = {e.rate_hz for e in exps}
    if len(rates) != 1:
        raise ValueError(f'recordings at different rates {sorted(rates)} Hz')
    sampling = mf.SamplingModel(rates.pop(), opts.latency_samples, opts.output)
    per: dict = {}
    for e in exps:
        per.setdefault((e.pose, e.axis), []).append(e.frf())
    keys = sorted(per, key=lambda k: (_pose_sort_key(k[0]), k[1]))
    poses = sorted({k[0] for k in keys}, key=_pose_sort_key)
    if opts.reference_pose is None:          # follow the recording
        opts = replace(opts, reference_pose='pose1' if 'pose1' in poses else poses[0])
    if opts.reference_pose not in poses:
        raise ValueError(f'reference pose {opts.reference_pose!r} is not among the recorded '
                         f"poses ({', '.join(poses)}); choose one of them")
    responses = {k: fre.average(per[k], label=f'{k[0]} {k[1]} mean of {len(per[k])}')
                 for k in keys}
    fits, reduced = {}, {}
    for i, key in enumerate(keys):
        say(f'fitting {i + 1}/{len(keys)}: {key[0]} {key[1]}')
        r = responses[key]
        fits[key] = mf.fit_two_mass(r.f_hz, r.H, r.std, opts.kp, opts.ki, sampling)
        reduced[key] = mf.fit_reduced(r.f_hz, r.H, r.std, opts.kp, opts.ki, sampling,
                                      band_hz=opts.reduced_band_hz,
                                      delay_s=fits[key].delay_s)
    res = IdentifyResult(opts, [str(p) for p in paths], exps, responses, per, fits, reduced,
                         sampling)
    ref = opts.reference_pose
    main = (ref, 'x') if (ref, 'x') in fits else keys[0]
    res.main_key = main
    say('small-gain checks')
    _robust_stability(res)
    return res


LINEAR_MODEL_FIGURES = ('M1', 'B1', 'M2', 'B2', 'k')
"""Order of the emulator's ``linear_model_<axis>`` parameter, kg, N s/m, kg, N s/m, N/m."""


class NoRecordedTruth(ValueError):
    """An emulator recording that does not carry the emulator's linear model."""


def recorded_truth(settings: dict, axis: str) -> dict | None:
    """
    Return the reference §1 figures the emulator really had on ``axis``, from the metadata.

    The identification node records every emulator parameter with each experiment
    (``emulator_parameters``); the emulator states its linear model at the start pose as the
    read-only ``linear_model_x``, ``_y``, ``_z`` = ``[M1, B1, M2, B2, k]`` (B1 with its joint
    viscous friction) and its delay as ``delay_s``. Nothing is rebuilt or imported from the
    emulator: `dob_control` only reads what it recorded.

    Parameters
    ----------
    settings : dict
        The ``experiment`` metadata of one recording (`recording.read_experiment`).
    axis : str
        ``'x'``, ``'y'`` or ``'z'``.

    Returns
    -------
    dict or None
        ``{'delay_s', 'M1', 'B1', 'M2', 'B2', 'k'}`` (s, kg, N s/m, kg, N s/m, N/m), or None
        when the recording is not from the emulator (no emulator parameters).

    Raises
    ------
    NoRecordedTruth
        The emulator's parameters are there but not its linear model (a recording made
        before the emulator stated it), or the model is not five numbers.

    """
    params = settings.get('emulator_parameters') or {}
    if not params:
        return None
    name = f'linear_model_{axis}'
    values = params.get(name)
    if values is None:
        raise NoRecordedTruth(f'the recordings carry no {name} among their emulator parameters '
                              '(recorded before the emulator stated its linear model): '
                              're-record them to compare with the truth')
    try:
        figures = [float(v) for v in values]
    except (TypeError, ValueError):
        figures = []
    if len(figures) != len(LINEAR_MODEL_FIGURES):
        raise NoRecordedTruth(f'{name} = {values!r} in the recordings: expected '
                              f"[{', '.join(LINEAR_MODEL_FIGURES)}]")
    truth = {'delay_s': float(params['delay_s'])} if 'delay_s' in params else {}
    truth.update(zip(LINEAR_MODEL_FIGURES, figures))
    return truth


def main_truth(res: IdentifyResult) -> dict | None:
    """`recorded_truth` of the main fit's (pose, axis), from its first experiment."""
    pose, axis = res.main_key
    for e in res.experiments:
        if (e.pose, e.axis) == (pose, axis):
            return recorded_truth(e.settings, axis)
    return None


def _reference_key(res: IdentifyResult, axis: str):
    key = (res.options.reference_pose, axis)
    if key in res.fits:
        return key
    same_axis = [k for k in res.fits if k[1] == axis]
    return sorted(same_axis, key=lambda k: _pose_sort_key(k[0]))[0]


def nominal_models(res: IdentifyResult, axis: str, tau_n: float | None = None) -> dict:
    ref = _reference_key(res, axis)
    fit, red = res.fits[ref], res.reduced[ref]
    return {'none': NoDob(), 'full': FullOrder(fit.pi, fit.dynamics),
            'reduced': Reduced(fit.kp, fit.ki, red.Mrn, red.Brn),
            'proposed': Proposed(res.options.tau_n if tau_n is None else tau_n)}


def _continuous_equivalent(res, key, ref):
    """
    Measured response mapped to the continuous, delay-free ``R`` domain through the reference fit.

    ``H_meas * R_ref / H_ref,sampled`` (so Delta^-1 compares like with like).
    """
    r = res.responses[key]
    fit = res.fits[ref]
    sampled = mf.model_response(fit, r.f_hz, res.sampling)
    R_ref = freqresp(RobotPlant(fit.pi, fit.dynamics, fit.delay_s).inner_loop(), r.f_hz)
    return r.H * R_ref / sampled, sampled


def _robust_stability(res: IdentifyResult) -> None:
    q = QFilter(res.options.fq_hz)
    for key in res.responses:
        axis = key[1]
        ref = _reference_key(res, axis)
        fit = res.fits[ref]
        plant = RobotPlant(fit.pi, fit.dynamics, fit.delay_s)
        P_c, sampled = _continuous_equivalent(res, key, ref)
        f = res.responses[key].f_hz
        res.delta_inv[key] = inverse_multiplicative_uncertainty(res.responses[key].H, sampled)
        out = {}
        for name, model in nominal_models(res, axis).items():
            if name == 'none':
                out[name] = {'spec': None, 'loop': None}
                continue
            out[name] = small_gain(plant, model, q, P_c, f)
        res.small_gain[key] = out
    # tau_n for which the proposed model passes at every measured pose and axis
    if all(key == _reference_key(res, key[1]) for key in res.responses):
        res.tau_n_feasible = None        # nothing but the reference pose: no uncertainty
        return
    grid = np.round(np.arange(0.004, 0.0801, 0.0005), 6)
    ok = []
    for tau in grid:
        good = True
        for key in res.responses:
            ref = _reference_key(res, key[1])
            fit = res.fits[ref]
            plant = RobotPlant(fit.pi, fit.dynamics, fit.delay_s)
            P_c, _ = _continuous_equivalent(res, key, ref)
            if key == ref:
                continue
            r = small_gain(plant, Proposed(float(tau)), q, P_c, res.responses[key].f_hz)
            if not r['spec'].holds:
                good = False
                break
        ok.append(good)
    ok = np.asarray(ok)
    if ok.any():
        # the contiguous feasible interval around the requested tau_n (or the first one)
        idx = np.flatnonzero(ok)
        i0 = int(np.argmin(np.abs(grid - res.options.tau_n)))
        if not ok[i0]:
            i0 = int(idx[0])
        lo = hi = i0
        while lo > 0 and ok[lo - 1]:
            lo -= 1
        while hi < len(grid) - 1 and ok[hi + 1]:
            hi += 1
        res.tau_n_feasible = (float(grid[lo]), float(grid[hi]),
                              bool(lo == 0), bool(hi == len(grid) - 1))


# ---------------------------------------------------------------------------------------------
# outputs
# ---------------------------------------------------------------------------------------------

def _sg_dict(r):
    if r is None:
        return None
    return {'holds': r.holds, 'margin': r.margin, 'margin_db': r.margin_db,
            'worst_hz': r.worst_hz}


def to_json(res: IdentifyResult, plots: dict | None = None) -> dict:
    o = res.options
    fits = {}
    for (pose, axis), fit in res.fits.items():
        d = fit.as_dict()
        d.update({k: v for k, v in res.reduced[(pose, axis)].as_dict().items()
                  if k in ('Mrn', 'Brn', 'tau_n', 'band_hz')})
        d['reduced_rms_rel_error'] = res.reduced[(pose, axis)].rms_rel_error
        d['n_experiments'] = len(res.per_experiment[(pose, axis)])
        d['n_periods'] = res.responses[(pose, axis)].n_periods
        d['median_rel_noise'] = float(np.median(res.responses[(pose, axis)].std
                                                / np.abs(res.responses[(pose, axis)].H)))
        fits.setdefault(pose, {})[axis] = d
    sg = {}
    for (pose, axis), models in res.small_gain.items():
        sg.setdefault(pose, {})[axis] = {m: ({'spec': _sg_dict(v['spec']),
                                              'loop': _sg_dict(v['loop'])}
                                             if v['spec'] is not None else None)
                                         for m, v in models.items()}
    lo_s, hi_s = TAU_N_USABLE_RANGE_S
    feas = res.tau_n_feasible
    return {
        'fit': res.main_fit(),
        'fit_std': res.fits[res.main_key].std_errors,
        'fit_of': f'{res.main_key[0]} {res.main_key[1]}',
        'fits': fits,
        'tau_n': {'value': res.main_fit()['tau_n'], 'rule': 'Brn / kin',
                  'spec_usable_range_s': [lo_s, hi_s],
                  'spec_usable_cutoff_hz': [1 / (2 * math.pi * hi_s),
                                            1 / (2 * math.pi * lo_s)],
                  'small_gain_feasible_s': (None if feas is None else
                                            {'low': feas[0], 'high': feas[1],
                                             'low_is_grid_edge': feas[2],
                                             'high_is_grid_edge': feas[3],
                                             'fq_hz': o.fq_hz})},
        'small_gain': {'fq_hz': o.fq_hz, 'tau_n': o.tau_n,
                       'reference': f'{o.reference_pose} fit of each axis',
                       'f_range_hz': [float(min(r.f_hz.min() for r in res.responses.values())),
                                      float(max(r.f_hz.max() for r in res.responses.values()))],
                       'results': sg},
        'options': {'kp': o.kp, 'ki': o.ki, 'output': o.output,
                    'latency_samples': o.latency_samples,
                    'reduced_band_hz': o.reduced_band_hz, 'rate_hz': res.sampling.rate_hz},
        'files': res.files,
        'experiments': [{'file': e.path, 'pose': e.pose, 'axis': e.axis,
                         'repetition': e.repetition,
                         'emulator_preset': e.settings.get('emulator_preset')}
                        for e in res.experiments],
        'plots': plots or {},
    }


def write_plots(res: IdentifyResult, out_dir: Path) -> dict:
    """
    Write ``identify_frf_<axis>.png`` and ``identify_small_gain_<axis>.png``; name -> path.

    The small-gain plot circles every measured line where a pose's ``|Delta^-1|`` lies
    below one of the loop gains (`crossings`) and names the pose, band and gains.
    """
    from dob_control.control.robust_stability import uncertainty_loop_gains
    from dob_control.reports import plot_style as ps
    out_dir.mkdir(parents=True, exist_ok=True)
    plots = {}

    def db(x):
        return 20 * np.log10(np.abs(x))

    axes = sorted({k[1] for k in res.responses})
    for axis in axes:
        keys = [k for k in res.responses if k[1] == axis]
        keys.sort(key=lambda k: _pose_sort_key(k[0]))
        ref = _reference_key(res, axis)
        fit = res.fits[ref]
        path = out_dir / f'identify_frf_{axis}.png'
        with ps.figure(path, (8, 7), 2, 1, sharex=True) as (fig, (am, ap)):
            r = res.responses[ref]
            am.fill_between(r.f_hz, db(np.maximum(np.abs(r.H) - 2 * r.std, 1e-9)),
                            db(np.abs(r.H) + 2 * r.std), color=ps.GREY, alpha=ps.BAND_ALPHA,
                            lw=0, label=f'{ref[0]} +-2 sigma (period-to-period noise)')
            for i, key in enumerate(keys):
                r = res.responses[key]
                st = ps.pose_style(i)
                am.semilogx(r.f_hz, db(r.H), lw=0.9, label=f'measured {key[0]}', **st)
                ap.semilogx(r.f_hz, np.degrees(np.unwrap(np.angle(r.H))), lw=0.9, **st)
            Hs = [res.responses[k].H for k in keys]
            if len(keys) > 1 and all(h.shape == Hs[0].shape for h in Hs):
                mean = np.mean(Hs, axis=0)
                f = res.responses[keys[0]].f_hz
                am.semilogx(f, db(mean), color=ps.OKABE_ITO[5], ls='-', lw=2,
                            label='mean of the poses')
                ap.semilogx(f, np.degrees(np.unwrap(np.angle(mean))), color=ps.OKABE_ITO[5],
                            ls='-', lw=2)
            fd = np.geomspace(res.responses[ref].f_hz.min(), res.responses[ref].f_hz.max(), 400)
            model = mf.model_response(fit, fd, res.sampling)
            am.semilogx(fd, db(model), color=ps.OKABE_ITO[6], ls='--', lw=1.5,
                        label=f'fit of {ref[0]} (sampled Td R)')
            ap.semilogx(fd, np.degrees(np.unwrap(np.angle(model))), color=ps.OKABE_ITO[6],
                        ls='--', lw=1.5)
            r = res.responses[ref]
            ps.call_out_overlap(am, r.f_hz, {f'measured {ref[0]}': db(r.H), 'its fit': db(
                mf.model_response(fit, r.f_hz, res.sampling))}, tol=0.5, unit='dB',
                where=(0.55, 0.55))
            am.set_ylabel('|V / Vi| (dB)')
            ap.set_ylabel('phase of V / Vi (deg)')
            ap.set_xlabel('frequency (Hz)')
            am.set_title(f'axis {axis}: command velocity Vi to measured velocity V')
            am.grid(True, which='both', alpha=0.3)
            ap.grid(True, which='both', alpha=0.3)
            ps.legend(am, loc='lower left', ncol=2)
        plots[f'frf_{axis}'] = str(path)

        path = out_dir / f'identify_small_gain_{axis}.png'
        with ps.figure(path, (8, 5)) as (fig, ax):
            others = [k for k in keys if k != ref]
            for i, key in enumerate(keys):
                if key == ref:
                    continue
                ax.semilogx(res.responses[key].f_hz, db(res.delta_inv[key]), lw=1,
                            label=f'|Delta^-1| {key[0]}', **ps.pose_style(i))
            fg = np.asarray(res.responses[ref].f_hz)
            plant = RobotPlant(fit.pi, fit.dynamics, fit.delay_s)
            gains = {}
            for name, model in nominal_models(res, axis).items():
                if name == 'none':
                    continue
                G, T = uncertainty_loop_gains(plant, model, QFilter(res.options.fq_hz), fg)
                colour = ps.MODEL_STYLE[name]['color']
                ax.semilogx(fg, db(G), color=colour, ls='-', lw=2, label=f'|G| {name}')
                ax.semilogx(fg, db(T), color=colour, ls=(0, (1, 1)), lw=1.5,
                            label=f'|G Q/Pn| {name}')
                gains[name] = (G, T)
            _mark_crossings(ax, res, others, gains)
            if not others:
                ax.text(0.5, 0.6, f'only the reference pose ({ref[0]}) was measured:\n'
                        'no |Delta^-1| to check the loop gains against',
                        transform=ax.transAxes, ha='center', va='center', fontsize=8,
                        bbox=dict(boxstyle='round', fc='white', ec=ps.GREY))
            ax.margins(y=0.05)
            ax.set_xlabel('frequency (Hz)')
            ax.set_ylabel('magnitude (dB)')
            ax.set_title(f'small gain, axis {axis}: fQ = {res.options.fq_hz:g} Hz, '
                         f'$\\tau_n$ = {res.options.tau_n:g} s, nominal R = {ref[0]} fit')
            ax.grid(True, which='both', alpha=0.3)
            ps.legend(ax, loc='lower left', ncol=2)
        plots[f'small_gain_{axis}'] = str(path)
    return plots


def crossings(res: IdentifyResult, key, gains: dict) -> list[dict]:
    """
    Where the measured ``|Delta^-1|`` of `key` lies below a loop gain (the check fails there).

    `gains` maps a model name to ``(G, G Q/Pn)`` on the measured lines of the reference
    pose (those of `key`). Returns one entry per pose and run of failing lines:
    ``{'f_lo', 'f_hi'}`` (Hz, first and last failing line), ``'f'`` and ``'db'`` (every
    failing line and its ``|Delta^-1|`` in dB) and ``'below'`` (the loop gains it is under,
    e.g. ``['|G Q/Pn| full']``).
    """
    f = np.asarray(res.responses[key].f_hz)
    d = np.abs(res.delta_inv[key])
    under = {}
    for name, (G, T) in gains.items():
        for reading, g in ((f'|G| {name}', G), (f'|G Q/Pn| {name}', T)):
            if np.shape(g) == f.shape:
                under[reading] = d < np.abs(g)
    if not under:
        return []
    bad = np.any(list(under.values()), axis=0)
    out = []
    for run in np.split(np.flatnonzero(bad), np.flatnonzero(np.diff(np.flatnonzero(bad)) > 1)
                        + 1):
        if run.size:
            out.append({'f_lo': float(f[run[0]]), 'f_hi': float(f[run[-1]]),
                        'f': f[run], 'db': 20 * np.log10(d[run]),
                        'below': [r for r, m in under.items() if m[run].any()]})
    return out


def _mark_crossings(ax, res, keys, gains) -> None:
    """Circle the lines where a pose's ``|Delta^-1|`` dips below a loop gain, and name them."""
    from dob_control.reports import plot_style as ps
    notes, first = [], True
    for key in keys:
        for c in crossings(res, key, gains):
            ax.plot(c['f'], c['db'], ls='none', marker='o', ms=7, mfc='none', mew=1.4,
                    color=ps.OKABE_ITO[6],
                    label='|Delta^-1| below a loop gain: the check fails' if first else '_')
            first = False
            span = (f"{c['f_lo']:.3g} Hz" if c['f_lo'] == c['f_hi']
                    else f"{c['f_lo']:.3g}-{c['f_hi']:.3g} Hz")
            notes.append(f"{key[0]} at {span}: below {', '.join(c['below'])}")
            up = len(notes) % 2 == 0            # alternate above / below: neighbours apart
            ax.annotate(key[0], (c['f'][0], c['db'][0]), xytext=(-5, 5 if up else -12),
                        textcoords='offset points', fontsize=7, ha='right',
                        color=ps.OKABE_ITO[6])
    if notes:
        ax.text(0.99, 0.98, '\n'.join(notes), transform=ax.transAxes, fontsize=7, ha='right',
                va='top', color=ps.OKABE_ITO[6],
                bbox=dict(boxstyle='round', fc='white', ec=ps.OKABE_ITO[6], alpha=0.9))


def _fmt(v, nd=4):
    return f'{v:.{nd}g}'


POORLY_DETERMINED_REL_SE = 0.10
"""Relative standard error above which the summary calls a fitted figure poorly determined."""


def _poorly_determined(res: IdentifyResult) -> str:
    """One line naming the fitted figures whose standard error exceeds 10 %."""
    weak, b1 = [], False
    for (pose, axis), fit in res.fits.items():
        for name, se in (fit.std_errors or {}).items():
            rel = se / abs(getattr(fit, name))
            if not rel <= POORLY_DETERMINED_REL_SE:
                weak.append(f'{pose} {axis} {name} ({rel:.0%})')
                b1 = b1 or name == 'B1'
    if not weak:
        return (f'Every fitted figure has a standard error below '
                f'{POORLY_DETERMINED_REL_SE:.0%}.')
    why = (' B1 moves the response least (it sits beside kp in the motor-side equation).'
           if b1 else '')
    return (f'Poorly determined by these data (standard error above '
            f'{POORLY_DETERMINED_REL_SE:.0%}): {", ".join(weak)}.{why} More data, or data '
            'with less friction and ripple in them, narrow it.')


def summary_markdown(res: IdentifyResult, plots: dict, truth: dict | None = None) -> str:
    o = res.options
    js = to_json(res, plots)
    lines = ['# Identification summary', '',
             f'{len(res.experiments)} multisine experiments from {len(res.files)} recording(s); '
             f'response from command velocity to measured velocity '
             '(' + ('finite difference of the measured pose' if o.output == 'pose'
                    else 'the velocity topic') + '), '
             f'{res.sampling.rate_hz:g} Hz, fitted as the exact sampled-data response of '
             f'Td R (hold, delay, sampler) with kp = {o.kp:g}, ki = {o.ki:g} given.', '',
             '## Fitted Td R (two-mass) and reduced model per pose and axis', '',
             '| pose | axis | exp. | delay [ms] | M1 | B1 | M2 | B2 | k | fit rms err | noise | '
             'Mrn | Brn | tau_n [s] |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|---|---|']
    for pose, axes in js['fits'].items():
        for axis, d in axes.items():
            lines.append(f"| {pose} | {axis} | {d['n_experiments']} | {d['delay_s'] * 1e3:.4g} | "
                         f"{_fmt(d['M1'])} | {_fmt(d['B1'])} | {_fmt(d['M2'])} | "
                         f"{_fmt(d['B2'])} | {_fmt(d['k'])} | {d['rms_rel_error']:.2%} | "
                         f"{d['median_rel_noise']:.2%} | {_fmt(d['Mrn'])} | {_fmt(d['Brn'])} | "
                         f"{d['tau_n']:.4f} |")
    lines += ['', 'Columns: exp. = multisine experiments averaged; delay (ms); M1, M2 (kg); B1, '
              'B2 (N s/m); k (N/m) of Td R; fit rms err = RMS of the relative fit error over '
              'the measured lines; noise = median relative period-to-period noise of the '
              'measured response; Mrn (kg), Brn (N s/m) of the reduced model; tau_n = '
              'Brn/kin (s).', '', _poorly_determined(res)]
    if truth:
        m = js['fit']
        se = js['fit_std'] or {}
        lines += ['', f"## {js['fit_of']} fit against the figures the robot really had", '',
                  "True: the emulator's own linear model on this axis at the pose, recorded "
                  'with the experiment (its linear_model and delay_s parameters: reference §1 '
                  'figures, B1 with the joint viscous friction). Standard error: '
                  "from the fit's Jacobian and residual, relative to the fitted value; a figure "
                  'with a large one is poorly determined by these data. Error: fitted / true - '
                  '1. Units as in the table above.', '',
                  '| figure | fitted | standard error | true | error |', '|---|---|---|---|---|']
        for k, v in truth.items():
            if k in m:
                rel = se.get(k, float('nan')) / abs(m[k])
                lines.append(f'| {k} | {_fmt(m[k], 6)} | {rel:.2%} | {_fmt(v, 6)} | '
                             f'{m[k] / v - 1:+.3%} |')
    t = js['tau_n']
    feas = t['small_gain_feasible_s']
    lines += ['', '## tau_n', '',
              f"tau_n = Brn/kin = {t['value']:.4f} s from the {js['fit_of']} reduced fit "
              f'(band up to {o.reduced_band_hz:g} Hz). Usable range of docs/reference.md §2: '
              f"{t['spec_usable_range_s'][0]}..{t['spec_usable_range_s'][1]} s (cut-off "
              f"{t['spec_usable_cutoff_hz'][0]:.1f}..{t['spec_usable_cutoff_hz'][1]:.1f} Hz)."]
    if feas:
        lo = ('<= ' if feas['low_is_grid_edge'] else '') + f"{feas['low']:.4f}"
        hi = ('>= ' if feas['high_is_grid_edge'] else '') + f"{feas['high']:.4f}"
        lines.append(f'From the data, the proposed model passes the small-gain check at every '
                     f'measured pose and axis (fQ {o.fq_hz:g} Hz) for tau_n from {lo} to {hi} s.')
    elif all(k == _reference_key(res, k[1]) for k in res.responses):
        lines.append('Only the reference pose was measured: no uncertainty to check tau_n '
                     'against.')
    else:
        lines.append('No tau_n on the grid 0.004..0.08 s passes the small-gain check at every '
                     'measured pose.')
    lines += ['',
              f'## Small gain (reference §2.2), fQ = {o.fq_hz:g} Hz, tau_n = {o.tau_n:g} s', '',
              f'Delta^-1 of each pose against the {o.reference_pose} fit of the same axis, on '
              f"the measured lines {js['small_gain']['f_range_hz'][0]:g}.."
              f"{js['small_gain']['f_range_hz'][1]:g} Hz. Margin = min |Delta^-1| / |G| "
              '(> 1 holds), worst frequency in brackets; the second figure is the loop the '
              'uncertainty sees, |G Q/Pn|. Columns: the measured pose and axis (the reference '
              'pose itself is not listed: it is the nominal R), then one column per nominal '
              "model, each cell 'holds' or 'fails' by |G|, its margin (unitless), the worst "
              'frequency, and after the slash the margin of |G Q/Pn|.', '',
              '| pose | axis | full | reduced | proposed |', '|---|---|---|---|---|']
    fails, loop_fails = [], []
    for pose, axes in js['small_gain']['results'].items():
        for axis, models in axes.items():
            if (pose, axis) == _reference_key(res, axis):
                continue
            cells = []
            for name in ('full', 'reduced', 'proposed'):
                v = models[name]
                s, lp = v['spec'], v['loop']
                mark = 'holds' if s['holds'] else '**fails**'
                cells.append(f"{mark} {s['margin']:.2f} ({s['worst_hz']:.1f} Hz) / "
                             f"{lp['margin']:.2f}")
                if not s['holds']:
                    fails.append(f'{name} at {pose} {axis}: |G| exceeds |Delta^-1| around '
                                 f"{s['worst_hz']:.1f} Hz (margin {s['margin']:.2f})")
                if not lp['holds']:
                    loop_fails.append(f'{name} at {pose} {axis}: |G Q/Pn| exceeds '
                                      f"|Delta^-1| around {lp['worst_hz']:.1f} Hz (margin "
                                      f"{lp['margin']:.2f})")
            lines.append(f'| {pose} | {axis} | ' + ' | '.join(cells) + ' |')
    lines += ['']
    checked = [k for k in res.small_gain if k != _reference_key(res, k[1])]
    if not checked:
        del lines[-3:]                 # no rows: drop the table header
        lines += ['No pose other than the reference was measured (' + ', '.join(
            f'{p} {a}' for p, a in res.small_gain) + '): the small-gain check has no data '
            'and shows nothing, neither a pass nor a failure. Record more poses '
            '(config/identification.yaml) to check the models against the pose change.']
    elif fails:
        lines += ['Where the reference §2.2 check fails:', ''] + [f'- {f}' for f in fails]
    else:
        lines += [f'Every model passes the reference §2.2 check (|G| < |Delta^-1|) at the '
                  f'{len(checked)} measured pose(s) and axis(es) other than the reference.']
    if loop_fails:
        lines += ['', 'With the loop the uncertainty actually sees (|G Q/Pn| < |Delta^-1|), '
                  'it fails for:', ''] + [f'- {f}' for f in loop_fails]
    lines += ['', '## Plots', ''] + [f'- `{Path(p).name}`: {k}' for k, p in plots.items()]
    lines += ['', '## Files', ''] + [f'- `{f}`' for f in res.files]
    return '\n'.join(lines) + '\n'
