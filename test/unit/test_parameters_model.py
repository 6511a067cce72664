"""The declarative parameter model (`dob_control.common.parameter_table`), loop health."""
import numpy as np
import pytest
import yaml

from dob_control.common.loop_health import Histogram, Window
from dob_control.common.parameter_table import Parameter, ParameterError, ParameterTable


def _table():
    def order(v):
        if not v['low'] < v['high']:
            raise ParameterError(f"low = {v['low']:g} must be below high = {v['high']:g}")
    return ParameterTable('demo', [
        Parameter('tau_n', 'double', 0.02, 'time constant', 's', bounds=(0.0, 1.0), gt=0.0),
        Parameter('n', 'int', 3, 'count', bounds=(1, 10)),
        Parameter('mode', 'string', 'a', 'mode', one_of=('a', 'b')),
        Parameter('axes', 'bool_array', [True, True, True], 'axes', element_names=('x', 'y', 'z')),
        Parameter('box', 'double_array', [0.0, 0.0, 0.0], 'corner', 'm', bounds=(-3.0, 3.0),
                  fixed_size=3),
        Parameter('pose', 'string', '1', 'pose', dynamic_typing=True, read_only=True),
        Parameter('low', 'double', 0.0, 'low'),
        Parameter('high', 'double', 1.0, 'high'),
    ], checks=[order])


@pytest.mark.parametrize('values, reason', [
    ({'tau_n': -1.0}, 'tau_n = -1 s: out of range; allowed 0 .. 1 s'),
    ({'tau_n': 0.0}, 'tau_n = 0 s: must be > 0 (allowed 0 .. 1 s, 0 excluded)'),
    ({'tau_n': float('nan')}, 'tau_n = nan s: out of range'),
    ({'tau_n': 'x'}, "tau_n = 'x': must be a floating-point number (0 .. 1 s)"),
    ({'n': 2.0}, 'n = 2.0: must be an integer (1 .. 10)'),
    ({'n': 11}, 'n = 11: out of range; allowed 1 .. 10'),
    ({'mode': 'c'}, "mode = 'c': unknown; allowed one of a, b"),
    ({'axes': [True, 'y', True]}, "element 1 (y) = 'y' is not true or false"),
    ({'axes': [True]}, '1 values given; must be 3 booleans for x, y, z'),
    ({'box': [0.0, 4.0, 0.0]}, 'box = [0, 4, 0]: element 1 = 4: out of range; allowed -3 .. 3 m'),
    ({'box': [0.0]}, 'box = [0]: needs 3 values, got 1'),
    ({'low': 2.0}, 'low = 2 must be below high = 1'),
    ({'nope': 1}, 'unknown parameter(s): nope'),
])
def test_refusals_name_value_and_allowed(values, reason):
    with pytest.raises(ParameterError) as err:
        _table().validate(values)
    assert reason in str(err.value)


def test_validate_completes_and_canonicalises():
    v = _table().validate({'tau_n': 1, 'box': [1, 2, 3], 'pose': 4})
    assert v['tau_n'] == 1.0 and isinstance(v['tau_n'], float)
    assert v['box'] == [1.0, 2.0, 3.0] and all(isinstance(x, float) for x in v['box'])
    assert v['pose'] == '4'            # dynamic typing: -p pose:=4 is the pose named '4'
    assert v['n'] == 3 and v['axes'] == [True, True, True]


def test_documents_come_from_the_table():
    t = _table()
    rows = t.help_rows()
    assert rows[0] == ('tau_n', 0.02, 's', 'time constant', '0 .. 1 s, > 0', False)
    assert t.read_only_names() == {'pose'}
    md = t.markdown().splitlines()
    assert len(md) == 2 + len(t.names) and '`tau_n`' in md[2] and '> 0' in md[2]
    gpl = yaml.safe_load(yaml.safe_dump(t.gpl_yaml()))['demo']
    assert gpl['tau_n'] == {'type': 'double', 'default_value': 0.02,
                            'description': 'time constant [s]', 'read_only': False,
                            'validation': {'bounds<>': [0.0, 1.0], 'gt<>': [0.0]}}
    assert gpl['box']['validation'] == {'element_bounds<>': [-3.0, 3.0], 'fixed_size<>': [3]}
    assert gpl['mode']['validation'] == {'one_of<>': [['a', 'b']]}


def test_window_matches_numpy_on_the_last_samples():
    rng = np.random.default_rng(3)
    x = rng.exponential(100.0, 8000)
    w = Window(5000)
    for v in x:
        w.add(v)
    s = w.summary()
    assert len(w) == 5000
    assert s['p99'] == pytest.approx(np.percentile(x[-5000:], 99))
    assert s['p99.9'] == pytest.approx(np.percentile(x[-5000:], 99.9))
    assert s['p50'] == pytest.approx(np.median(x[-5000:]))
    assert s['max'] == x[-5000:].max()
    assert Window().summary() == {'p50': 0.0, 'p99': 0.0, 'p99.9': 0.0, 'max': 0.0}


def test_histogram_percentile_is_the_upper_bin_edge():
    h = Histogram(bin_us=10.0, bins=5)
    for us in (1.0, 12.0, 15.0, 31.0, 999.0):
        h.add(us)
    assert h.total == 5 and h.max_us == 999.0
    assert h.percentile(20) == 10.0          # 1 of 5 in [0, 10)
    assert h.percentile(50) == 20.0          # 3 of 5 by the end of [10, 20)
    assert h.percentile(99) == 50.0          # the last bin collects 999
    assert Histogram().percentile(50) is None
