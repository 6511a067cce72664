"""
Paper-style plots of the closed-loop step experiments, in the project's style (`plot_style`).

- ``velocity_<speed>_fq<fQ>.png``: left, the measured velocity after the step for each
  method (No DOB, reduced, proposed at each tau_n) at one speed and Q cut-off, the
  reference Vr dashed, with the transient window marked; right, the steady-state error
  ``V - Vr`` from `STEADY_START_S` after the step to the end, one trace per method stacked
  with a fixed offset (each trace's zero line drawn), so that ripple of similar size can be
  told apart and compared;
- ``rms_<speed>.png``: steady-state RMS velocity error per method and fQ (bar chart, the value
  on each bar);
- ``tau_sweep_<speed>_fq<fQ>.png``: steady RMS error and transient overshoot against tau_n
  when a run set holds three or more tau_n of the proposed model at one speed and fQ.
"""
from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from dob_control import paper
from dob_control import plot_style as ps
from dob_control.step_recordings import (MODEL_ORDER, STEADY_START_S, TRANSIENT_S, StepRun,
                                         stopped_at)


def _groups(runs):
    """(speed, fQ) -> runs; the No-DOB run of a speed joins every fQ group of that speed."""
    by_speed = defaultdict(list)
    for r in runs:
        by_speed[r.speed].append(r)
    groups = {}
    for speed, rs in by_speed.items():
        nones = [r for r in rs if r.model == 'none']
        fqs = sorted({r.q_cutoff_hz for r in rs if r.model != 'none'})
        for fq in fqs or [None]:
            groups[(speed, fq)] = nones + [r for r in rs if r.model != 'none'
                                           and r.q_cutoff_hz == fq]
    return groups


def _order(run):
    return (MODEL_ORDER.get(run.model, 9),
            -(run.tau_n or 0))


def run_label(run: StepRun) -> str:
    """Legend text of a run: 'No DOB', 'reduced', 'proposed, τn = 0.05 s'."""
    if run.short_method == 'No DOB':
        return 'No DOB'
    if run.model == 'proposed':
        return ps.tau_label(run.tau_n)
    return run.model


def _styles(runs) -> list[dict]:
    """One model -> its `MODEL_STYLE`; several runs of a model -> distinct series styles."""
    models = [r.model if r.short_method != 'No DOB' else 'none' for r in runs]
    if len(set(models)) == len(models):
        return [ps.model_style(m) for m in models]
    return [ps.series_style(i) for i in range(len(runs))]


def plot_velocity(runs, path: Path, title: str) -> None:
    runs = sorted(runs, key=_order)
    styles = _styles(runs)
    vr = runs[0].step_velocity
    ts = runs[0].step_time_s
    t_end = max(r.t[-1] for r in runs) - ts
    with ps.figure(path, (10, 4.4), 1, 2, gridspec_kw={'width_ratios': [1, 1.3]}) as (fig, axs):
        ax, az = axs
        grid = np.arange(0.0, min(1.0, t_end), 0.002)
        on_grid = {}
        for r, st in zip(runs, styles):
            t = r.t - ts
            ax.plot(t, r.v * 1e3, label=run_label(r), **st)
            on_grid[run_label(r)] = np.interp(grid, t, r.v * 1e3)
        ax.axhline(vr * 1e3, label='Vr (reference)', **ps.REFERENCE_STYLE)
        ax.axvspan(0, TRANSIENT_S, color=ps.GREY, alpha=0.12, lw=0,
                   label=f'transient window ({TRANSIENT_S:g} s)')
        ps.call_out_overlap(ax, grid, on_grid, tol=0.01 * abs(vr) * 1e3, where=(0.35, 0.04))
        ax.set_xlim(-0.1, min(1.0, t_end))
        ax.set_xlabel('time after the step (s)')
        ax.set_ylabel('velocity V (mm/s)')
        ax.set_title('step response')
        ps.legend(ax, loc='lower right', fontsize=7)
        # steady state: V - Vr of each run, stacked
        errs, stops = [], []
        for r in runs:
            t = r.t - ts
            s = t >= STEADY_START_S
            stop = stopped_at(t[t >= 0], r.v[t >= 0], vr)
            stops.append(stop)
            errs.append((t[s], (r.v[s] - vr) * 1e3))
        # a run that stopped following (a limit) is drawn up to its stop, and marked there
        # (up to where V last was within 10 % of Vr before the stop)
        cuts = []
        for (t, e), stop in zip(errs, stops):
            near = np.flatnonzero((t < stop) & (np.abs(e) <= 100 * abs(vr))) \
                if stop is not None else np.arange(t.size)
            cuts.append(t[near[-1]] if near.size else -np.inf)
        shown = [e[t <= cut] for (t, e), cut in zip(errs, cuts)]
        spread = max(float(np.ptp(e)) for e in shown if e.size) if errs else 1.0
        gap = float(np.ceil(1.1 * spread * 10) / 10) or 0.1
        for i, ((t, e), r, st, stop, cut) in enumerate(zip(errs, runs, styles, stops, cuts)):
            off = -i * gap
            az.axhline(off, color=ps.GREY, lw=0.6, ls=':')
            keep = t <= cut
            az.plot(t[keep], e[keep] + off, label='_' + run_label(r), **st)
            stopped = ''
            if stop is not None:
                az.plot([stop], [off], marker='X', ms=8, color=st['color'], ls='none',
                        label='_stop')
                az.annotate(f'stopped following at {stop:.2f} s (a limit)', (stop, off),
                            xytext=(-6, 12), textcoords='offset points', fontsize=7,
                            ha='right', color=st['color'])
                stopped = ', stopped'
            az.text(0.01, off + 0.4 * gap,
                    f'{run_label(r)}: RMS {np.sqrt(np.mean(e ** 2)):.3f} mm/s{stopped}',
                    transform=az.get_yaxis_transform(), fontsize=7,
                    va='center', ha='left', color=st['color'],
                    bbox=dict(fc='white', ec='none', alpha=0.7, pad=0.5))
        az.set_ylim(-(len(runs) - 0.5) * gap, 0.6 * gap)
        az.set_yticks([-i * gap for i in range(len(runs))], ['0'] * len(runs))
        az.set_xlabel('time after the step (s)')
        az.set_ylabel(f'V - Vr (mm/s), traces {gap:g} mm/s apart')
        az.set_title(f'steady state, from {STEADY_START_S:g} s after the step '
                     "(dotted: each trace's zero)")
        fig.suptitle(title)


def plot_rms(rows, path: Path, speed: str) -> None:
    rows = [r for r in rows if r['speed'] == speed]
    labels = list(dict.fromkeys(r['short_method'] for r in rows))
    fqs = sorted({r['q_cutoff_hz'] for r in rows if r['q_cutoff_hz'] is not None})
    width = 0.8 / max(1, len(fqs))
    x = np.arange(len(labels))
    with ps.figure(path, (max(4.5, 0.9 * len(labels) + 2.0), 3.4)) as (fig, ax):
        bar_sets = []
        nones = [r for r in rows if r['model'] == 'none']
        if nones and labels and labels[0] == 'No DOB':      # fQ does not matter: one bar
            v = nones[0]['rms_error'] * 1e3
            bar_sets.append((ax.bar([0], [v], width, color=ps.MODEL_STYLE['none']['color'],
                                    label='No DOB'), [v]))
        hatches = ('', '//', '..', 'xx', '\\\\')
        for j, fq in enumerate(fqs or [None]):
            vals = []
            for lab in labels:
                match = [r for r in rows if r['short_method'] == lab and r['model'] != 'none'
                         and r['q_cutoff_hz'] == fq]
                vals.append(match[0]['rms_error'] * 1e3 if match else np.nan)
            bar_sets.append((ax.bar(x + (j - (len(fqs) - 1) / 2) * width, vals, width,
                                    color=ps.OKABE_ITO[(5, 1, 3, 7, 2)[j % 5]],
                                    hatch=hatches[j % len(hatches)], edgecolor='white',
                                    label=f'fQ = {fq:g} Hz' if fq is not None else None),
                             vals))
        top = 0.0
        for bars, vals in bar_sets:
            for b, v in zip(bars, vals):
                if np.isfinite(v):
                    top = max(top, v)
                    ax.annotate(f'{v:.3f}', (b.get_x() + b.get_width() / 2, v), fontsize=6.5,
                                ha='center', va='bottom')
        ax.set_ylim(0, 1.2 * top if top > 0 else 1)
        ax.set_xticks(x, [lab.replace('Proposed ', 'proposed τn = ') + (' s' if lab.startswith(
            'Proposed') else '') for lab in labels], rotation=15, ha='right')
        ax.set_ylabel('steady RMS of V - Vr (mm/s)')
        ax.set_title(f'{speed}: RMS error from {STEADY_START_S:g} s after the step to the end')
        if fqs:
            ps.legend(ax, loc='upper right')


def plot_tau_sweep(rows, path: Path, speed: str, fq: float) -> None:
    pts = sorted((r['tau_n'], r['rms_error'], r['overshoot_pct']) for r in rows
                 if r['speed'] == speed and r['model'] == 'proposed' and r['q_cutoff_hz'] == fq)
    none = [r['rms_error'] for r in rows if r['speed'] == speed and r['model'] == 'none']
    red = [r for r in rows if r['speed'] == speed and r['model'] == 'reduced'
           and r['q_cutoff_hz'] == fq]
    tau, rms, ov = (np.array(c) for c in zip(*pts))
    with ps.figure(path, (6.0, 4.0)) as (fig, ax):
        ax.axvspan(*(1e3 * t for t in paper.TAU_N_USABLE_S), color=ps.OKABE_ITO[4],
                   alpha=ps.BAND_ALPHA, lw=0, zorder=0,
                   label='usable τn (reference §2)')
        ax.plot(tau * 1e3, rms * 1e3, marker='o', color=ps.OKABE_ITO[3], ls='-',
                label='proposed: steady RMS error')
        if none:
            ax.axhline(none[0] * 1e3, color='black', ls=':', label='No DOB: steady RMS error')
        if red:
            ax.axhline(red[0]['rms_error'] * 1e3, color=ps.OKABE_ITO[6], ls='-.',
                       label='reduced: steady RMS error')
        ax.set_xlabel('τn (ms)')
        ax.set_ylabel('steady RMS of V - Vr (mm/s)')
        ax.set_ylim(0, 1.3 * max([*rms * 1e3, *(np.array(none) * 1e3)]))
        a2 = ax.twinx()
        a2.plot(tau * 1e3, ov, marker='s', ms=4, color=ps.OKABE_ITO[5], ls='--',
                label='proposed: transient overshoot (right axis)')
        if red:
            a2.axhline(red[0]['overshoot_pct'], color=ps.OKABE_ITO[1], ls=(0, (1, 1)),
                       label='reduced: transient overshoot (right axis)')
        a2.set_ylabel('transient overshoot (%)')
        a2.set_ylim(0, max(1.0, 1.3 * max([*ov, *(r['overshoot_pct'] for r in red)])))
        a2.grid(False)
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = a2.get_legend_handles_labels()
        leg = a2.legend(h1 + h2, l1 + l2, loc='upper center', fontsize=6.5, ncol=2)
        leg.set_zorder(5)
        ax.set_title(f'τn sweep of the proposed model, {speed}, fQ = {fq:g} Hz')


def _slug(speed: str) -> str:
    return speed.replace(' ', '').replace('/', '')


def write_plots(runs: list[StepRun], rows: list[dict], out: Path) -> list[Path]:
    """Write all plots of a set of runs into `out`; return the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for (speed, fq), rs in sorted(_groups(runs).items(), key=lambda kv: (kv[0][0], kv[0][1] or 0)):
        name = f'velocity_{_slug(speed)}' + (f'_fq{fq:g}' if fq is not None else '') + '.png'
        plot_velocity(rs, out / name, f'Vr step {rs[0].step_velocity:g} m/s along '
                      f'{rs[0].axis}' + (f', fQ = {fq:g} Hz' if fq is not None else ''))
        written.append(out / name)
    for speed in dict.fromkeys(r['speed'] for r in rows):
        name = f'rms_{_slug(speed)}.png'
        plot_rms(rows, out / name, speed)
        written.append(out / name)
        for fq in sorted({r['q_cutoff_hz'] for r in rows if r['speed'] == speed
                          and r['model'] == 'proposed'}):
            taus = {r['tau_n'] for r in rows if r['speed'] == speed and r['model'] == 'proposed'
                    and r['q_cutoff_hz'] == fq}
            if len(taus) >= 3:
                name = f'tau_sweep_{_slug(speed)}_fq{fq:g}.png'
                plot_tau_sweep(rows, out / name, speed, fq)
                written.append(out / name)
    return written
