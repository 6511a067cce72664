"""
Every figure of `make demo`'s analysis, `report`, `identify`, `step` and `steps`, checked.

The verbs run in-process on small inputs (the shipped bags/, a synthetic set of step
recordings with the demo's three methods and a three-point tau_n sweep, one report cut-off);
`plot_style.capture` collects each saved Figure, and each is checked for what a reader needs
at a glance and a program can see:

- every legend lies inside the figure's canvas;
- every labelled series of an axes appears in a legend of the figure (legends complete);
- no two lines of one axes share colour *and* line style (and marker);
- every numeric axis with tick labels has a label with a unit in brackets, ``(mm/s)``, ``(-)``
  for a unitless quantity (categorical axes, whose ticks are names, are exempt);
- no line leaves the plot vertically: every finite point inside the shown x range is inside
  the y range;
- no axis repeats a tick label (a stacked panel whose ticks all read "0" has no scale);
- one name per setting ('No DOB', never 'none'; 'reduced', 'proposed' in lower case; tau_n
  as the subscripted symbol), fQ with at most three significant digits, units in ( );

and the figures of issue 19 item 11 for what each must show (tuned and paper runs side by
side, bars on their labels, the small-gain margins marked, the failing lines circled, the
tune plots' admissible region, dips and shortfalls).
"""
import math
import re
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgba

from dob_control.cli.main import main
from dob_control.reports import plot_style

BAGS = Path(__file__).resolve().parents[2] / 'bags' / 'identification'
UNIT = re.compile(r'\([^()]+\)')
VR = 0.0393
TUNED_FQ = 6.507477754901005
"""fQ of a tuned controller (Hz), as `tune` writes it: more digits than a reader needs."""
TUNE_BAGS = [str(BAGS / f'linear_pose{p}_x_rep1.mcap') for p in (1, 4)]


def _record(path, model, tau_n, v_of_t, duration=3.0, step_time=1.0, fq=7.5):
    from geometry_msgs.msg import TwistStamped, Vector3Stamped

    from dob_control.recording.writer import Recorder
    params = dict(nominal_model=model, tau_n=tau_n, q_cutoff_hz=fq, kpn=100.0, kin=400.0,
                  mrn=2.5, brn=20.0, enabled=True)
    meta = dict(experiment='step', step_axis='x', step_velocity=VR, step_time_s=step_time,
                duration_s=duration, controller_parameters=params)
    with Recorder(path, metadata=meta) as rec:
        for k in range(int(round(duration / 0.002)) + 1):
            ns = k * 2_000_000
            t = ns * 1e-9
            for topic in ('/robot/velocity', '/dob_controller/command_velocity'):
                m = TwistStamped()
                m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 1_000_000_000)
                m.twist.linear.x = float(v_of_t(t - step_time))
                rec.write(topic, m, ns)
            d = Vector3Stamped()
            d.header.stamp.sec, d.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            rec.write('/dob_controller/disturbance', d, ns)
    return str(path)


def _response(tau, zeta, ripple):
    """Second-order step response with time constant-ish `tau` and a 3 Hz ripple, m/s."""
    wn = 1 / tau

    def v(s):
        if s < 0:
            return 0.0
        wd = wn * math.sqrt(1 - zeta ** 2)
        y = 1 - math.exp(-zeta * wn * s) * (math.cos(wd * s) + zeta * wn / wd * math.sin(wd * s))
        return VR * y + ripple * math.sin(2 * math.pi * 3 * s)
    return v


@pytest.fixture(scope='module')
def figures(tmp_path_factory):
    """``{verb: [(path, Figure), ...]}`` of one run of each verb."""
    tmp = tmp_path_factory.mktemp('figures')
    bags = tmp / 'steps'
    bags.mkdir()
    runs = [_record(bags / 'none.mcap', 'none', 0.05, _response(0.03, 0.5, 0.0015)),
            _record(bags / 'red.mcap', 'reduced', 0.05, _response(0.015, 0.3, 0.0008))]
    for tau in (0.0163, 0.0265, 0.05):
        runs.append(_record(bags / f'p{tau}.mcap', 'proposed', tau,
                            _response(0.02 + tau / 4, 0.9, 0.0004)))
    tuned = _record(bags / 'tuned.mcap', 'proposed', 0.039, _response(0.025, 0.9, 0.0003),
                    fq=TUNED_FQ)
    calls = {
        'steps': ['steps', *runs, '--out', str(tmp / 'steps_out')],
        'demo': ['steps', *runs[:2], runs[-1], '--out', str(tmp / 'demo_out')],
        'verify': ['steps', runs[0], runs[-1], tuned, '--out', str(tmp / 'verify_out')],
        'report': ['report', '--out', str(tmp / 'report'), '--fq', '15'],
        'step': ['predict', '--fq', '15', '--out', str(tmp / 'step')],
        'identify': ['identify', str(BAGS / 'linear_pose1_x_rep1.mcap'),
                     str(BAGS / 'linear_pose2_x_rep1.mcap'),
                     str(BAGS / 'linear_pose4_x_rep1.mcap'), '--out', str(tmp / 'id'),
                     '--quiet'],
        'identify_realistic': ['identify', str(BAGS / 'realistic_pose1_x_rep1.mcap'),
                               '--out', str(tmp / 'idr'), '--quiet', '--truth'],
        'tune': ['tune', *TUNE_BAGS, '--out', str(tmp / 'tune'), '--quiet'],
    }
    out = {}
    for name, argv in calls.items():
        with plot_style.capture() as figs:
            assert main(argv) == 0, name
        out[name] = (list(figs), Path(argv[argv.index('--out') + 1]))
    return out


EXPECTED = {
    'steps': {'velocity_slow_fq7.5.png', 'rms_slow.png', 'tau_sweep_slow_fq7.5.png'},
    'demo': {'velocity_slow_fq7.5.png', 'rms_slow.png'},
    'verify': {'velocity_slow.png', 'velocity_slow_fq6.51.png', 'velocity_slow_fq7.5.png',
               'rms_slow.png'},
    'report': {'bode_nominal_models.png', 'step_responses.png', 'small_gain.png'},
    'step': {'step_responses.png'},
    'identify': {'identify_frf_x.png', 'identify_small_gain_x.png'},
    'identify_realistic': {'identify_frf_x.png', 'identify_small_gain_x.png'},
    'tune': {'tune_margin_map.png', 'tune_step.png', 'tune_attenuation.png'},
}


def _all(figures):
    for verb, (figs, _) in figures.items():
        for path, fig in figs:
            yield f'{verb}:{path.name}', fig


def test_every_png_written_is_checked(figures):
    for verb, (figs, out) in figures.items():
        written = {p.name for p in out.glob('*.png')}
        assert written == EXPECTED[verb], verb
        assert {p.name for p, _ in figs} == written, verb


def _legends(fig):
    legs = list(fig.legends)
    for ax in fig.axes:
        if ax.get_legend() is not None:
            legs.append(ax.get_legend())
    return legs


def test_legends_inside_the_canvas_and_complete(figures):
    for name, fig in _all(figures):
        renderer = fig.canvas.get_renderer()
        box = fig.bbox
        legs = _legends(fig)
        texts = set()
        for leg in legs:
            b = leg.get_window_extent(renderer)
            assert (b.x0 >= box.x0 - 1 and b.y0 >= box.y0 - 1 and b.x1 <= box.x1 + 1
                    and b.y1 <= box.y1 + 1), f'{name}: legend outside the figure'
            texts |= {t.get_text() for t in leg.get_texts()}
        for ax in fig.axes:
            for art in [*ax.get_lines(), *ax.collections, *ax.patches, *ax.containers]:
                label = art.get_label()
                if label and not label.startswith('_'):
                    assert label in texts, f'{name}: {label!r} is in no legend'


def _style_key(line):
    dashes = getattr(line, '_unscaled_dash_pattern', (None, None))[1]
    return (to_rgba(line.get_color()), line.get_linestyle(),
            tuple(dashes) if dashes else None, line.get_marker())


def test_no_two_series_alike_in_one_axes(figures):
    for name, fig in _all(figures):
        for i, ax in enumerate(fig.axes):
            seen = {}
            for line in ax.get_lines():
                if not line.get_visible() or len(np.atleast_1d(line.get_xdata())) <= 2:
                    continue                    # axhline / axvline marks, not series
                key = _style_key(line)
                assert key not in seen, (f'{name} axes {i}: {line.get_label()!r} looks like '
                                         f'{seen[key]!r}')
                seen[key] = line.get_label()


def _has_tick_labels(axis):
    return axis.get_visible() and any(t.get_visible() and t.get_text()
                                      for t in axis.get_ticklabels())


def test_every_axis_labelled_with_a_unit(figures):
    for name, fig in _all(figures):
        for i, ax in enumerate(fig.axes):
            if not ax.get_visible():
                continue
            for axis, label in ((ax.xaxis, ax.get_xlabel()), (ax.yaxis, ax.get_ylabel())):
                if not _has_tick_labels(axis):
                    continue                    # shared axis: labelled where its ticks are
                if any(re.search('[a-zA-Z]{2}', t.get_text()) for t in axis.get_ticklabels()):
                    continue                    # categorical: ticks are names
                assert UNIT.search(label), f'{name} axes {i}: label {label!r} without a unit'


def test_no_curve_leaves_the_plot(figures):
    for name, fig in _all(figures):
        for i, ax in enumerate(fig.axes):
            x0, x1 = sorted(ax.get_xlim())
            y0, y1 = sorted(ax.get_ylim())
            for line in ax.get_lines():
                x = np.asarray(line.get_xdata(), float)
                y = np.asarray(line.get_ydata(), float)
                if x.size <= 2:
                    continue
                shown = np.isfinite(x) & np.isfinite(y) & (x >= x0) & (x <= x1)
                tol = 1e-6 * (y1 - y0)
                outside = shown & ((y < y0 - tol) | (y > y1 + tol))
                assert not outside.any(), (f'{name} axes {i}: {line.get_label()!r} leaves the '
                                           f'y range {y0:g}..{y1:g}')


def _texts(fig):
    """Every text a reader sees in `fig`: titles, labels, legends, tick labels, notes."""
    from matplotlib.text import Text
    return [t.get_text() for t in fig.findobj(Text) if t.get_visible() and t.get_text()]


def _by_name(figures, verb, name):
    return next(fig for path, fig in figures[verb][0] if path.name == name)


def test_no_axis_repeats_a_tick_label(figures):
    for name, fig in _all(figures):
        for i, ax in enumerate(fig.axes):
            for axis in (ax.xaxis, ax.yaxis):
                if not axis.get_visible():
                    continue
                lo, hi = sorted(axis.get_view_interval())
                pairs = zip(axis.get_ticklabels(), axis.get_ticklocs())
                ticks = [t.get_text() for t, loc in pairs
                         if t.get_visible() and t.get_text() and lo <= loc <= hi]
                assert len(ticks) == len(set(ticks)), f'{name} axes {i}: ticks {ticks}'


def test_one_name_per_setting_and_units_in_parentheses(figures):
    for name, fig in _all(figures):
        for text in _texts(fig):
            assert not re.search(r'\bnone\b', text), f'{name}: {text!r} says none, not No DOB'
            assert not re.search(r'\b(Reduced|Proposed|Full)\b', text), f'{name}: {text!r}'
            plain = re.sub(r'\$[^$]*\$', '', text)          # outside mathtext
            assert 'τn' not in plain and 'tau_n' not in plain, \
                f'{name}: {text!r}: tau_n is the symbol $\\tau_n$'
            for fq in re.findall(r'fQ\s*=?\s*([0-9.]+)', text):
                assert len(fq.replace('.', '').lstrip('0')) <= 3, f'{name}: {text!r}'
        for ax in fig.axes:
            for label in (ax.get_xlabel(), ax.get_ylabel()):
                assert '[' not in label, f'{name}: label {label!r}: units go in ( )'


def test_overlap_notes_carry_their_unit(figures):
    found = 0
    for name, fig in _all(figures):
        for text in _texts(fig):
            for m in re.finditer(r'max difference ([-+0-9.e]+)( \S+)?', text):
                found += 1
                assert m.group(2) and not m.group(2)[1].isdigit(), f'{name}: {text!r}'
    assert found                          # the frf of the fit and the step panels have some


def test_steady_error_panels_have_a_scale(figures):
    fig = _by_name(figures, 'demo', 'velocity_slow_fq7.5.png')
    panels = [ax for ax in fig.axes if ax.get_ylabel().startswith('V - Vr')]
    assert len(panels) == 3                      # one panel per run
    assert len({ax.get_ylim() for ax in panels}) == 1      # one scale for all
    titles = [ax.get_title(loc='left') for ax in panels]
    assert [t.split(':')[0] for t in titles] == ['No DOB', 'reduced',
                                                 'proposed, $\\tau_n$ = 0.05 s']
    assert all('mm/s' in t for t in titles)


def test_tuned_and_paper_runs_side_by_side(figures):
    fig = _by_name(figures, 'verify', 'velocity_slow.png')
    step = next(ax for ax in fig.axes if ax.get_title() == 'step response')
    labels = [ln.get_label() for ln in step.get_lines() if not ln.get_label().startswith('_')]
    assert 'No DOB' in labels
    assert f'proposed, $\\tau_n$ = 0.039 s, fQ = {TUNED_FQ:.3g} Hz' in labels
    assert 'proposed, $\\tau_n$ = 0.05 s, fQ = 7.5 Hz' in labels


def test_rms_bars_sit_on_their_labels(figures):
    for verb in ('verify', 'demo', 'steps'):
        fig = _by_name(figures, verb, 'rms_slow.png')
        ax = fig.axes[0]
        ticks = list(ax.get_xticks())
        bars = [p for p in ax.patches if p.get_height() > 0]
        assert len(bars) == len(ticks), verb         # one fQ per setting here: one bar each
        for b in bars:
            centre = b.get_x() + b.get_width() / 2
            assert min(abs(centre - t) for t in ticks) < 1e-9, verb


def test_small_gain_marks_each_readings_worst_margin(figures):
    from dataclasses import replace

    from dob_control.control import paper
    from dob_control.control.step_prediction import AnalysisSetup
    from dob_control.reports.analysis import small_gain_data
    setup = replace(AnalysisSetup(), tau_n=paper.TAU_N_S)
    _, gains, margins = small_gain_data(setup, paper.SMALL_GAIN_FQ_HZ)
    fig = _by_name(figures, 'report', 'small_gain.png')
    panels = [ax for ax in fig.axes if ax.get_ylabel()]
    assert len(panels) == len(margins)
    failed = 0
    for ax, (name, by_var) in zip(panels, margins.items()):
        notes = ' '.join(t.get_text() for t in ax.texts)
        lo, hi = ax.get_ylim()
        for k in (0, 1):
            worst = min((m[k] for m in by_var.values()), key=lambda r: r.margin)
            assert f'{worst.margin_db:+.1f} dB at {worst.worst_hz:.1f} Hz' in notes, name
            if not worst.holds:
                failed += 1
                assert 'FAILS' in notes and 'FAILS' in ax.get_title(), name
            g = 20 * np.log10(np.abs(gains[name][k]))
            assert lo <= g.min() and g.max() + 20 <= hi     # the loop gains and the crossing
        assert hi - lo < 100                            # not the 125 dB of the whole |Delta^-1|
    assert failed            # the full model's |T_Delta| reading fails at fQ 15 Hz


def test_identify_circles_every_line_below_a_loop_gain(figures):
    fig = _by_name(figures, 'identify', 'identify_small_gain_x.png')
    ax = fig.axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    dinv = {k: v for k, v in lines.items() if k.startswith('|Delta^-1| pose')}
    loops = [v for k, v in lines.items() if k.startswith('|G')]
    circles = [ln for ln in ax.get_lines() if ln.get_marker() == 'o'
               and ln.get_linestyle() == 'None']
    marked = {(float(x), float(y)) for ln in circles
              for x, y in zip(ln.get_xdata(), ln.get_ydata())}
    expected = set()
    for ln in dinv.values():
        x, y = np.asarray(ln.get_xdata()), np.asarray(ln.get_ydata())
        below = np.zeros(x.size, bool)
        for g in loops:
            below |= y < np.interp(x, np.asarray(g.get_xdata()), np.asarray(g.get_ydata()))
        expected |= {(float(a), float(b)) for a, b in zip(x[below], y[below])}
    assert expected                              # pose 4 dips below the loop gains
    assert marked == expected
    notes = ' '.join(t.get_text() for t in ax.texts)
    assert 'pose4 at' in notes and 'pose2 at' not in notes


def test_tune_plots_say_what_is_admissible_and_why_not(figures):
    import json
    out = figures['tune'][1]
    js = json.loads((out / 'tune.json').read_text())
    fig = _by_name(figures, 'tune', 'tune_margin_map.png')
    ax = fig.axes[0]
    assert any('//' in (getattr(c, 'hatches', None) or []) for c in ax.collections)
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(t.startswith('admissible') for t in legend)
    for name in ('tune_step.png', 'tune_attenuation.png'):
        fig = _by_name(figures, 'tune', name)
        ax = fig.axes[0]
        legend = [t.get_text() for t in ax.get_legend().get_texts()]
        for p in js['paper']:
            mine = [t for t in legend if t.startswith(p['label'].split(' (')[0])]
            assert len(mine) == 1
            over = max(e['step']['overshoot_pct'] for e in p['per_pose_axis'].values())
            short = (p['margin'] < js['margin_required'] or not p['stable']
                     or p['delay_margin_s'] < js['min_delay_margin_s']
                     or over > js['max_overshoot_pct'])
            assert ('not admissible' in mine[0]) == short, mine
    ax = _by_name(figures, 'tune', 'tune_step.png').axes[0]
    assert ax.get_xlabel() == 'time after the step (s)' and ax.get_xlim()[1] <= 1.0
    ax = _by_name(figures, 'tune', 'tune_attenuation.png').axes[0]
    dots = [ln for ln in ax.get_lines() if ln.get_linestyle() == 'None']
    lines_found = any(e.get('disturbance_lines') for e in js['chosen']['per_pose_axis'].values())
    assert bool(dots) == lines_found
    assert ('no disturbance lines' in ax.get_title()) == (not lines_found)


def test_isolated_dips_are_single_points_not_slopes():
    from dob_control.tuning.plots import isolated_dips
    ramp = np.add.outer(np.linspace(0, 30, 12), np.linspace(-20, 10, 15))
    assert not isolated_dips(ramp).any()
    specks = ramp.copy()
    specks[4, 6] -= 20
    specks[4, 7] -= 20                   # two side by side are both found
    found = isolated_dips(specks)
    assert set(zip(*np.nonzero(found))) == {(4, 6), (4, 7)}
