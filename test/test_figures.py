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
  the y range.
"""
import math
import re
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgba

from dob_control import plot_style
from dob_control.cli.main import main

BAGS = Path(__file__).resolve().parents[1] / 'bags' / 'identification'
UNIT = re.compile(r'\([^()]+\)')
VR = 0.0393


def _record(path, model, tau_n, v_of_t, duration=3.0, step_time=1.0, fq=7.5):
    from geometry_msgs.msg import TwistStamped, Vector3Stamped

    from dob_control.recording import Recorder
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
    calls = {
        'steps': ['steps', *runs, '--out', str(tmp / 'steps_out')],
        'demo': ['steps', *runs[:2], runs[-1], '--out', str(tmp / 'demo_out')],
        'report': ['report', '--out', str(tmp / 'report'), '--fq', '15'],
        'step': ['predict', '--fq', '15', '--out', str(tmp / 'step')],
        'identify': ['identify', str(BAGS / 'linear_pose1_x_rep1.mcap'),
                     str(BAGS / 'linear_pose2_x_rep1.mcap'), '--out', str(tmp / 'id'),
                     '--quiet'],
        'identify_realistic': ['identify', str(BAGS / 'realistic_pose1_x_rep1.mcap'),
                               '--out', str(tmp / 'idr'), '--quiet', '--truth'],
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
    'report': {'bode_nominal_models.png', 'step_responses.png', 'small_gain.png'},
    'step': {'step_responses.png'},
    'identify': {'identify_frf_x.png', 'identify_small_gain_x.png'},
    'identify_realistic': {'identify_frf_x.png', 'identify_small_gain_x.png'},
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
