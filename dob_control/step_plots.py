"""
Paper-style figures of the closed-loop step experiments (matplotlib, no display needed).

- ``velocity_<speed>_fq<fQ>.png``: measured velocity vs time for each method (No DOB,
  reduced, proposed) at one speed and Q cut-off, the reference dashed; the right panel zooms on
  the steady state (from `STEADY_START_S` after the step) where friction and cogging show;
- ``rms_<speed>.png``: steady-state RMS velocity error per method and fQ (bar chart);
- ``tau_sweep_<speed>_fq<fQ>.png``: RMS error and overshoot against tau_n when a run set holds
  several tau_n of the proposed model at one speed and fQ.
"""
from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from dob_control.step_results import STEADY_START_S, StepRun

COLOURS = {'none': '#444444', 'reduced': '#d62728', 'full': '#9467bd'}
PROPOSED_CMAP = 'viridis'


def _style():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    plt.rcParams.update({'font.family': 'serif', 'font.size': 9, 'axes.grid': True,
                         'grid.alpha': 0.3, 'axes.linewidth': 0.8, 'lines.linewidth': 1.0,
                         'legend.fontsize': 7.5, 'legend.frameon': False,
                         'savefig.dpi': 150, 'figure.dpi': 100})
    return plt


def _colour(run: StepRun, proposed_index: int, n_proposed: int):
    if run.model == 'proposed':
        import matplotlib
        cmap = matplotlib.colormaps[PROPOSED_CMAP]
        return cmap(0.15 + 0.65 * proposed_index / max(1, n_proposed - 1))
    return COLOURS.get(run.model, '#1f77b4')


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
    return ({'none': 0, 'full': 1, 'reduced': 2, 'proposed': 3}.get(run.model, 9),
            -(run.tau_n or 0))


def plot_velocity(runs, path: Path, title: str):
    plt = _style()
    runs = sorted(runs, key=_order)
    proposed = [r for r in runs if r.model == 'proposed']
    fig, (ax, az) = plt.subplots(1, 2, figsize=(7.2, 3.1), gridspec_kw={'width_ratios': [1, 1.4]})
    vr = runs[0].step_velocity
    ts = runs[0].step_time_s
    for r in runs:
        c = _colour(r, proposed.index(r) if r in proposed else 0, len(proposed))
        t = r.t - ts
        ax.plot(t, r.v * 1e3, color=c, label=r.short_method)
        s = t >= STEADY_START_S
        az.plot(t[s], r.v[s] * 1e3, color=c, label=r.short_method)
    for a in (ax, az):
        a.axhline(vr * 1e3, color='k', ls='--', lw=0.8, label='reference')
        a.set_xlabel('time after the step (s)')
    ax.set_xlim(-0.1, min(1.0, max(r.t[-1] for r in runs) - ts))
    ax.set_ylabel('velocity (mm/s)')
    ax.set_title('transient')
    az.set_title(f'steady state (from {STEADY_START_S:g} s after the step)')
    handles, labels = az.get_legend_handles_labels()
    fig.legend(handles, labels, loc='lower center', ncol=len(labels), bbox_to_anchor=(0.5, 0.0))
    fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    fig.savefig(path)
    plt.close(fig)


def plot_rms(rows, path: Path, speed: str):
    plt = _style()
    rows = [r for r in rows if r['speed'] == speed]
    labels = list(dict.fromkeys(r['short_method'] for r in rows))
    fqs = sorted({r['q_cutoff_hz'] for r in rows if r['q_cutoff_hz'] is not None})
    fig, ax = plt.subplots(figsize=(max(3.5, 0.9 * len(labels) + 1.5), 2.8))
    width = 0.8 / max(1, len(fqs))
    x = np.arange(len(labels))
    bar_sets = []
    nones = [r for r in rows if r['model'] == 'none']
    if nones and labels and labels[0] == 'No DOB':      # fQ does not matter: one bar
        bar_sets.append((ax.bar([0], [nones[0]['rms_error'] * 1e3], width,
                                color=COLOURS['none'], label='No DOB'),
                         [nones[0]['rms_error'] * 1e3]))
    for j, fq in enumerate(fqs or [None]):
        vals = []
        for lab in labels:
            match = [r for r in rows if r['short_method'] == lab and r['model'] != 'none'
                     and r['q_cutoff_hz'] == fq]
            vals.append(match[0]['rms_error'] * 1e3 if match else np.nan)
        bar_sets.append((ax.bar(x + (j - (len(fqs) - 1) / 2) * width, vals, width,
                                label=f'fQ {fq:g} Hz' if fq is not None else None), vals))
    for bars, vals in bar_sets:
        for b, v in zip(bars, vals):
            if np.isfinite(v):
                ax.annotate(f'{v:.2f}', (b.get_x() + b.get_width() / 2, v), fontsize=6,
                            ha='center', va='bottom')
    ax.set_xticks(x, labels, rotation=20, ha='right')
    ax.set_ylabel('steady RMS velocity error (mm/s)')
    ax.set_title(f'{speed}: RMS error from {STEADY_START_S:g} s after the step to the end',
                 fontsize=9)
    if fqs:
        ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_tau_sweep(rows, path: Path, speed: str, fq: float):
    plt = _style()
    pts = sorted((r['tau_n'], r['rms_error'], r['overshoot_pct']) for r in rows
                 if r['speed'] == speed and r['model'] == 'proposed' and r['q_cutoff_hz'] == fq)
    none = [r['rms_error'] for r in rows if r['speed'] == speed and r['model'] == 'none']
    red = [r['rms_error'] for r in rows if r['speed'] == speed and r['model'] == 'reduced'
           and r['q_cutoff_hz'] == fq]
    tau, rms, ov = (np.array(c) for c in zip(*pts))
    fig, ax = plt.subplots(figsize=(4.6, 3.3))
    ax.plot(tau * 1e3, rms * 1e3, 'o-', color='#2ca02c', label='proposed: RMS error')
    if none:
        ax.axhline(none[0] * 1e3, color=COLOURS['none'], ls=':', label='No DOB')
    if red:
        ax.axhline(red[0] * 1e3, color=COLOURS['reduced'], ls='--', label='reduced')
    ax.axvspan(16.3, 30.0, color='0.9', zorder=0, label='usable tau_n (reference §2)')
    ax.set_xlabel('tau_n (ms)')
    ax.set_ylabel('steady RMS error (mm/s)')
    a2 = ax.twinx()
    a2.plot(tau * 1e3, ov, 's--', color='#1f77b4', ms=3, label='overshoot')
    a2.set_ylabel('overshoot (%)')
    a2.grid(False)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = a2.get_legend_handles_labels()
    fig.legend(h1 + h2, l1 + l2, loc='lower center', ncol=3, fontsize=6.5,
               bbox_to_anchor=(0.5, 0.0))
    ax.set_title(f'tau_n sweep, {speed}, fQ {fq:g} Hz', fontsize=9)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    fig.savefig(path)
    plt.close(fig)


def write_plots(runs: list[StepRun], rows: list[dict], out: Path) -> list[Path]:
    """All figures for a set of runs into `out`; the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for (speed, fq), rs in sorted(_groups(runs).items(), key=lambda kv: (kv[0][0], kv[0][1] or 0)):
        name = f"velocity_{speed.replace(' ', '').replace('/', '')}" + \
               (f'_fq{fq:g}' if fq is not None else '') + '.png'
        plot_velocity(rs, out / name, f'Vr step {rs[0].step_velocity:g} m/s along '
                      f'{rs[0].axis}' + (f', fQ {fq:g} Hz' if fq is not None else ''))
        written.append(out / name)
    for speed in dict.fromkeys(r['speed'] for r in rows):
        name = f"rms_{speed.replace(' ', '').replace('/', '')}.png"
        plot_rms(rows, out / name, speed)
        written.append(out / name)
        for fq in sorted({r['q_cutoff_hz'] for r in rows if r['speed'] == speed
                          and r['model'] == 'proposed'}):
            taus = {r['tau_n'] for r in rows if r['speed'] == speed and r['model'] == 'proposed'
                    and r['q_cutoff_hz'] == fq}
            if len(taus) >= 3:
                name = f"tau_sweep_{speed.replace(' ', '').replace('/', '')}_fq{fq:g}.png"
                plot_tau_sweep(rows, out / name, speed, fq)
                written.append(out / name)
    return written
