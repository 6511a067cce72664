"""
The tuning scripts (delay_margin.sh, tune_and_verify.sh) refuse bad arguments before any work.

One line, exit 2, no output folder. `dob-analyze tune` itself: test/unit/test_tune.py.
"""
import subprocess
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).resolve().parents[2] / 'scripts'


@pytest.mark.parametrize('script,args,words', [
    ('delay_margin.sh', ['-x'], 'unknown option'),
    ('delay_margin.sh', ['--bogus'], 'unknown option'),
    ('delay_margin.sh', ['-p', 'bogus'], 'preset'),
    ('delay_margin.sh', ['-t', '0'], 'out of range'),
    ('delay_margin.sh', ['-y', 'nope'], 'not found'),
    ('tune_and_verify.sh', ['-p', 'bogus'], 'preset'),
    ('tune_and_verify.sh', ['-m', '-1'], '-m -1: negative'),
    ('tune_and_verify.sh', ['-m', '0'], 'out of range'),
    ('tune_and_verify.sh', ['extra'], 'unexpected argument'),
])
def test_scripts_refuse_bad_arguments_in_one_line_before_any_work(tmp_path, script, args,
                                                                  words):
    out = tmp_path / 'never'
    p = subprocess.run(['sh', str(SCRIPTS / script), '-o', str(out), *args],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, (p.stdout, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], p.stderr
    assert not out.exists()
