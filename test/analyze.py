"""
`dob-analyze` run in-process, for the unit tests of its verbs.

`run` calls `dob_control.cli.main.main` (what the installed ``dob-analyze`` console script
calls) with ``argv`` and returns what a subprocess would: the exit status, stdout and stderr.
That the installed command and ``python -m dob_control.cli.main`` are that function is
test/unit/test_cli_analyze.py's and test/integration/test_bad_input.py's.
"""
from __future__ import annotations

import contextlib
import io
import subprocess


def run(*argv) -> subprocess.CompletedProcess:
    """Return the exit status, stdout and stderr of ``dob-analyze ARGV``, run in-process."""
    from dob_control.cli.main import main
    args = [str(a) for a in argv]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(args)
        except SystemExit as stop:                  # argparse, --help
            code = stop.code if isinstance(stop.code, int) else 2
    return subprocess.CompletedProcess(['dob-analyze', *args], code, out.getvalue(),
                                       err.getvalue())
