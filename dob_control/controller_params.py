"""
The `dob_controller` node's parameters, without ROS: table, defaults and validation.

The node turns `PARAMS` into ``ParameterDescriptor``s (description with the unit, range,
read-only flag) and calls `validate` on every candidate parameter set in its
``add_on_set_parameters_callback``: a set is accepted only if every nominal model it
describes can be built and gives a realisable, stable ``Q Pn^-1`` at the interface rate.
A refusal changes nothing and carries a reason that names the value and what is allowed.

Validation order (the reason reports the first failure):

1. ranges of single values (the node's descriptors enforce the same ranges first; repeated
   here so the ROS-free check is complete and NaN/inf is refused);
2. ``nominal_model`` one of ``none, full, reduced, proposed``; ``axes`` three booleans for
   x, y, z (a bool array survives YAML both ways: rcl's parser reads a bare ``y`` as a
   boolean, and PyYAML, which ``ros2 param dump`` uses, writes the string ``y`` bare);
3. ``q_cutoff_hz`` strictly between 0 and the Nyquist rate ``rate_hz / 2``;
4. every model (``full``, ``reduced``, ``proposed``, not only the selected one, so that a
   later switch cannot fail) has relative degree one (``Q Pn^-1`` proper) and ``Q Pn^-1``
   stable (`dob.check_observer_stable`: the zeros of ``Pn`` in the open left half-plane).
   Values at the edge of a range reach this check: ``tau_n = 0``, ``kpn = 0`` (relative
   degree two), ``full_ki = 0`` or ``full_b2 = 0`` (zeros of ``Pn`` on the imaginary axis).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dob_control.dob import check_observer_stable, continuous_observer
from dob_control.nominal_models import (MODEL_NAMES, FullOrder, Proposed, QFilter, Reduced,
                                        inverse_split, make_model)
from dob_control.plant import PIController, TwoMass

AXES = ('x', 'y', 'z')


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: ``kind`` in {'double', 'string', 'bool', 'bool_array'}."""

    name: str
    kind: str
    default: Any
    description: str
    unit: str = ''
    low: float | None = None          # inclusive range (doubles)
    high: float | None = None
    read_only: bool = False
    choices: tuple[str, ...] = ()
    constraints: str = ''

    def full_description(self) -> str:
        unit = f' [{self.unit}]' if self.unit else ''
        return f'{self.description}{unit}'

    def range_text(self) -> str:
        if self.kind == 'bool_array':
            return f"{len(self.choices)} booleans for {', '.join(self.choices)}"
        if self.choices:
            return 'one of ' + ', '.join(self.choices)
        if self.low is not None:
            return f'{self.low:g} .. {self.high:g} {self.unit}'.rstrip()
        return ''


_TD = TwoMass()
_PI = PIController()

PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('nominal_model', 'string', 'proposed',
              'Nominal model Pn of the DOB: none (Vi = Vr), full (PI + two-mass R), reduced '
              '(PI + single mass), proposed (1/(tau_n s + 1))', choices=MODEL_NAMES),
    ParamSpec('tau_n', 'double', 0.01875,
              'Time constant of the proposed model 1/(tau_n s + 1); tau_n = Brn/kin matches the '
              'reduced model at low frequency; usable range 0.0163..0.0300 s '
              '(docs/reference.md §2)',
              's', 0.0, 1.0, constraints='> 0'),
    ParamSpec('q_cutoff_hz', 'double', 15.0,
              'Cut-off fQ of the Q-filter wQ/(s + wQ), wQ = 2 pi fQ; below the Nyquist rate '
              'rate_hz/2', 'Hz', 0.0, 5000.0, constraints='> 0 and < rate_hz/2'),
    ParamSpec('kpn', 'double', 2000.0, 'Reduced model: proportional gain of the nominal PI',
              'N s/m', 0.0, 1e7, constraints='> 0'),
    ParamSpec('kin', 'double', 40000.0, 'Reduced model: integral gain of the nominal PI',
              'N/m', 0.0, 1e9, constraints='> 0'),
    ParamSpec('mrn', 'double', 50.0, 'Reduced model: nominal single mass Mrn', 'kg',
              0.0, 1e6),
    ParamSpec('brn', 'double', 750.0, 'Reduced model: nominal damping Brn', 'N s/m',
              0.0, 1e7),
    ParamSpec('full_kp', 'double', _PI.kp, 'Full model: proportional gain of the PI',
              'N s/m', 0.0, 1e7, constraints='> 0'),
    ParamSpec('full_ki', 'double', _PI.ki, 'Full model: integral gain of the PI', 'N/m',
              0.0, 1e9),
    ParamSpec('full_m1', 'double', _TD.M1, 'Full model: motor-side mass M1', 'kg', 0.0, 1e6,
              constraints='> 0'),
    ParamSpec('full_b1', 'double', _TD.B1, 'Full model: motor-side damping B1', 'N s/m',
              0.0, 1e7),
    ParamSpec('full_m2', 'double', _TD.M2, 'Full model: link-side mass M2', 'kg', 0.0, 1e6,
              constraints='> 0'),
    ParamSpec('full_b2', 'double', _TD.B2, 'Full model: link-side damping B2', 'N s/m',
              0.0, 1e7),
    ParamSpec('full_k', 'double', _TD.k, 'Full model: joint stiffness k', 'N/m', 0.0, 1e10,
              constraints='> 0'),
    ParamSpec('axes', 'bool_array', [True, True, True],
              'Axes the DOB acts on, one boolean each for x, y, z (e.g. [true, false, false]: '
              'x only); the others pass Vr through (a removed axis fades its estimate out '
              'with the Q time constant)', choices=AXES),
    ParamSpec('enabled', 'bool', True,
              'Commanding motion; false = stop at once: Vi = 0, the robot holds the last '
              'command (within max_command_lead_m of its measured pose), observer '
              'restarted; true again resumes from there with a fresh observer'),
    ParamSpec('rate_hz', 'double', 500.0,
              'Interface rate; must equal the emulator/robot rate_hz (the pose command is '
              'integrated with T = 1/rate_hz)', 'Hz', 1.0, 10000.0, read_only=True),
    ParamSpec('d_limit', 'double', 0.1,
              'Clamp on |d_hat| per axis (anti-windup on the Q state)', 'm/s', 0.0, 10.0),
    ParamSpec('max_command_speed', 'double', 0.25,
              'Clamp on |Vi| per axis; keep it below the robot/emulator max_speed', 'm/s',
              0.0, 10.0),
    ParamSpec('max_command_lead_m', 'double', 0.02,
              'Largest distance per axis between the position command and the measured '
              'position; a command that would lead further means the robot is not following: '
              'the axis stalls (re-anchors on the measured position, observer restarted, '
              'WARN on /diagnostics) until the reference leads away or stall_retry_s passes. '
              'The default covers the lag of the delay and inner loop (about 3.5 mm at '
              '0.12 m/s) and what the DOB adds against friction', 'm', 1e-4, 1.0),
    ParamSpec('stall_retry_s', 'double', 1.0,
              'Robot time after which a stalled axis tries to follow its reference again',
              's', 0.01, 60.0),
    ParamSpec('reference_timeout_s', 'double', 0.5,
              'A reference stream silent for this long (robot time) is a stopped input: Vr '
              'ramps to zero over reference_ramp_s (WARN on /diagnostics); publish at 10 Hz or '
              'more (ros2 topic pub -r 10); 0 = off, for lockstep experiments that schedule '
              'their references ahead', 's', 0.0, 3600.0),
    ParamSpec('reference_ramp_s', 'double', 0.25,
              'Duration of the ramp of Vr to zero after a reference timeout (0 = at once)',
              's', 0.0, 10.0),
    ParamSpec('measurement_timeout_s', 'double', 0.1,
              'No new measurement for this long (wall clock) -> HOLD: stop commanding, report; '
              'on resumption the observer is reset and the command restarts from the last one',
              's', 0.001, 60.0),
    ParamSpec('require_reference', 'bool', True,
              'Send no command until a first reference message has arrived (in lockstep the '
              'run does not start before the experiment node publishes)'),
    ParamSpec('reset_on_fault', 'bool', True,
              'Reset the observer state when the robot reports a fault on /diagnostics'),
    ParamSpec('frame_id', 'string', 'base_link', 'Frame of the pose commands',
              read_only=True),
)

POSITIVE = ('tau_n', 'q_cutoff_hz', 'kpn', 'kin', 'full_kp', 'full_m1', 'full_m2', 'full_k')
"""Parameters whose range includes 0 for the descriptor but that must be > 0."""

PARAMS_BY_NAME = {p.name: p for p in PARAMS}
DEFAULTS = {p.name: p.default for p in PARAMS}


class ParamError(ValueError):
    """A refused parameter set; ``str(err)`` is the reason given to the caller."""


@dataclass(frozen=True)
class ControllerConfig:
    """A validated parameter set, with the objects the controller runs on."""

    values: dict
    model: Any                       # the selected nominal model
    q_cutoff_hz: float
    period_s: float
    axes_mask: np.ndarray            # bool (3,), True where the observer acts (``axes``)
    models: dict = field(default_factory=dict)   # every model the set describes


def build_model(name: str, values: dict):
    """Build the nominal model `name` from the flat parameter values."""
    pi = PIController(values['full_kp'], values['full_ki'])
    dyn = TwoMass(values['full_m1'], values['full_b1'], values['full_m2'], values['full_b2'],
                  values['full_k'])
    return make_model(name, tau_n=values['tau_n'], kpn=values['kpn'], kin=values['kin'],
                      mrn=values['mrn'], brn=values['brn'], pi=pi, dynamics=dyn)


def _model_figures(name: str) -> str:
    return {'proposed': 'tau_n', 'reduced': 'kpn, kin, mrn, brn',
            'full': 'full_kp, full_ki, full_m1, full_b1, full_m2, full_b2, full_k'}[name]


def check_model(model, q: QFilter, values: dict) -> None:
    """Raise ParamError when ``Q Pn^-1`` of `model` is not proper or not stable."""
    name = model.name
    figures = ', '.join(f'{k}={values[k]:g}' for k in _model_figures(name).split(', '))
    try:
        inverse_split(model)
    except (ValueError, ZeroDivisionError, np.linalg.LinAlgError):
        raise ParamError(f'{name} model with {figures}: Pn must have relative degree one so '
                         'that Q Pn^-1 is proper (realisable)') from None
    try:
        check_observer_stable(model, q)
        A, *_ = continuous_observer(model, q)
        poles = np.linalg.eigvals(A)
    except ValueError:
        poles = None
    except np.linalg.LinAlgError:
        raise ParamError(f'{name} model with {figures}: Q Pn^-1 cannot be built') from None
    # a margin against round-off: zeros of Pn on the imaginary axis count as unstable
    if poles is None or np.any(poles.real >= -1e-9 * np.maximum(1.0, np.abs(poles))):
        if poles is None:
            A, *_ = continuous_observer(model, q)
            poles = np.linalg.eigvals(A)
        worst = poles[np.argmax(poles.real)]
        raise ParamError(f'{name} model with {figures}: Q Pn^-1 is unstable (pole at '
                         f'{worst.real:.4g}{worst.imag:+.4g}j rad/s; Pn must be minimum phase: '
                         'every zero in the open left half-plane)')


def _check_single(spec: ParamSpec, value) -> Any:
    if spec.kind == 'double':
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamError(f'{spec.name} = {value!r}: must be a floating-point number '
                             f'({spec.range_text()})')
        value = float(value)
        if not math.isfinite(value) or not (spec.low <= value <= spec.high):
            raise ParamError(f'{spec.name} = {value:g} {spec.unit}: out of range; allowed '
                             f'{spec.range_text()}'.replace('  ', ' '))
        return value
    if spec.kind == 'bool':
        if not isinstance(value, bool):
            raise ParamError(f'{spec.name} = {value!r}: must be true or false')
        return value
    if spec.kind == 'string':
        if not isinstance(value, str):
            raise ParamError(f'{spec.name} = {value!r}: must be a string')
        if spec.choices and value not in spec.choices:
            raise ParamError(f"{spec.name} = '{value}': unknown; allowed "
                             f'{spec.range_text()}')
        return value
    if spec.kind == 'bool_array':
        try:
            value = list(value)
        except TypeError:
            raise ParamError(f'{spec.name} = {value!r}: must be {spec.range_text()}') from None
        bad = [f'element {i} ({spec.choices[i] if i < len(spec.choices) else "extra"}) = '
               f'{v!r}' for i, v in enumerate(value) if not isinstance(v, bool)]
        if bad or len(value) != len(spec.choices):
            what = bad[0] + ' is not true or false' if bad else f'{len(value)} values given'
            raise ParamError(f'{spec.name} = {plain(value)}: {what}; must be '
                             f'{spec.range_text()}, e.g. [true, false, true]')
        return value
    raise AssertionError(spec.kind)


def plain(value) -> str:
    """Format a value as a user typed it: lists as [a, b], booleans lower case, no Python reprs."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return f"'{value}'"
    if isinstance(value, float):
        return f'{value:g}'
    if hasattr(value, '__iter__'):       # list, tuple, array('d'), numpy array
        return '[' + ', '.join(plain(v) for v in value) + ']'
    return str(value)


def validate(values: dict) -> ControllerConfig:
    """Check a complete candidate parameter set; the validated config or ParamError."""
    unknown = set(values) - set(PARAMS_BY_NAME)
    if unknown:
        raise ParamError(f'unknown parameter(s): {", ".join(sorted(unknown))}')
    v = dict(DEFAULTS)
    v.update(values)
    for name, spec in PARAMS_BY_NAME.items():
        v[name] = _check_single(spec, v[name])
    for name in POSITIVE:
        if not v[name] > 0:
            spec = PARAMS_BY_NAME[name]
            raise ParamError(f'{name} = {v[name]:g} {spec.unit}: must be > 0 '
                             f'(allowed {spec.range_text()}, 0 excluded)')
    nyquist = 0.5 * v['rate_hz']
    if not v['q_cutoff_hz'] < nyquist:
        raise ParamError(f"q_cutoff_hz = {v['q_cutoff_hz']:g} Hz: must be below the Nyquist "
                         f"rate {nyquist:g} Hz of the {v['rate_hz']:g} Hz interface "
                         f'(allowed 0 < fQ < {nyquist:g} Hz)')
    q = QFilter(v['q_cutoff_hz'])
    models = {}
    for name in ('proposed', 'reduced', 'full'):
        with np.errstate(all='ignore'):
            try:
                m = build_model(name, v)
            except ValueError as err:
                raise ParamError(f'{name} model: {err}') from None
            check_model(m, q, v)
        models[name] = m
    models['none'] = build_model('none', v)
    mask = np.array(v['axes'], bool)
    return ControllerConfig(values=v, model=models[v['nominal_model']],
                            q_cutoff_hz=v['q_cutoff_hz'], period_s=1.0 / v['rate_hz'],
                            axes_mask=mask, models=models)


def describe_markdown() -> str:
    """Return the parameter table in Markdown (for the README)."""
    rows = ['| parameter | type | default | unit | range | description |',
            '|---|---|---|---|---|---|']
    for p in PARAMS:
        ro = ' (read-only)' if p.read_only else ''
        rng = p.range_text() if not p.constraints else f'{p.range_text()}, {p.constraints}'
        rows.append(f'| `{p.name}` | {p.kind}{ro} | `{p.default}` | {p.unit} | {rng} | '
                    f'{p.description} |')
    return '\n'.join(rows)


__all__ = ['PARAMS', 'PARAMS_BY_NAME', 'DEFAULTS', 'ParamSpec', 'ParamError', 'ControllerConfig',
           'plain', 'validate', 'build_model', 'check_model', 'describe_markdown', 'AXES',
           'FullOrder', 'Reduced', 'Proposed']
