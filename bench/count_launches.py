"""
Count the Python interpreters a pytest run launches, per test module.

Usage::

    python bench/count_launches.py [PYTEST ARGS ...]     # default: -q test -p no:randomly

runs ``python -m pytest ARGS`` under ``strace -f --seccomp-bpf -v -e trace=execve`` (only
execve calls stop the tracee, so the run slows little) and reads the trace: every
successful execve of a Python interpreter (a ``python*`` binary, or a script whose ``#!`` line
names one: the node executables, ``dob-analyze``, the fake ``ros2``, the real ``ros2``) is one
launch per process (`count`); ``fork`` without ``exec`` (multiprocessing's fork context) is
none. Each launch is
charged to the test module in its ``PYTEST_CURRENT_TEST`` environment variable, which pytest
sets for the test being run and its children inherit (a launch without it: '(none)', e.g. the
pytest process itself). Prints one line per module, heaviest first, the total, and pytest's
exit status; the trace stays in ``$TMPDIR/count_launches.trace``.

Not part of ``make bench`` (it is not a ``bench_*.py``): it needs strace and runs the suite.
"""
from __future__ import annotations

import collections
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

LINE = re.compile(r'^(\d+)\s+execve\("((?:[^"\\]|\\.)*)", \[(.*?)\], \[(.*)\]\) = 0')
EXIT = re.compile(r'^(\d+)\s+\+\+\+ (?:exited|killed)')
ENV_TEST = re.compile(r'"PYTEST_CURRENT_TEST=((?:[^"\\]|\\.)*)"')


def is_python(path: str, _cache: dict = {}) -> bool:
    """Return whether executing ``path`` starts a Python interpreter (binary or #! script)."""
    if path not in _cache:
        name = os.path.basename(path)
        result = name.startswith('python')
        if not result:
            try:
                with open(path, 'rb') as f:
                    head = f.readline(200)
                result = head.startswith(b'#!') and b'python' in head
            except OSError:
                result = False
        _cache[path] = result
    return _cache[path]


def module_of(current_test: str) -> str:
    """Return the test module's path of a ``PYTEST_CURRENT_TEST`` value."""
    return current_test.split('::', 1)[0] if current_test else '(none)'


def count(trace: Path) -> collections.Counter:
    """
    Return launches per test module read from an strace execve trace.

    One per process (PID) that executes a Python interpreter: the venv's rclpy wheels
    re-execute Python in the same process at start-up (its ``site`` import), which is one
    launch, not two.
    """
    per_module, seen = collections.Counter(), set()
    for line in trace.read_text(errors='replace').splitlines():
        gone = EXIT.match(line)
        if gone:                           # its PID may be another process's later
            seen.discard(gone.group(1))
            continue
        m = LINE.match(line)
        if not m or m.group(1) in seen or not is_python(m.group(2)):
            continue
        seen.add(m.group(1))
        env = ENV_TEST.search(m.group(4))
        per_module[module_of(env.group(1) if env else '')] += 1
    return per_module


def main(argv: list[str]) -> int:
    if argv[:1] == ['--trace']:             # count an existing trace
        per_module = count(Path(argv[1]))
        for module, n in per_module.most_common():
            print(f'{n:5d}  {module}')
        print(f'{sum(per_module.values()):5d}  in all')
        return 0
    args = argv or ['-q', 'test', '-p', 'no:randomly']
    trace = Path(tempfile.gettempdir()) / 'count_launches.trace'
    cmd = ['strace', '-f', '--seccomp-bpf', '-q', '-v', '-s', '4096',
           '-e', 'trace=execve', '-e', 'signal=none', '-o', str(trace),
           sys.executable, '-m', 'pytest', *args]
    code = subprocess.call(cmd)
    per_module = count(trace)
    for module, n in per_module.most_common():
        print(f'{n:5d}  {module}')
    print(f'{sum(per_module.values()):5d}  in all (pytest exit status {code})')
    return code


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
