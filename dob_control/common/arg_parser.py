"""An argparse parser whose errors are one line that says what to do."""
from __future__ import annotations

import argparse
import sys


class OneLineParser(argparse.ArgumentParser):
    """
    Reports a bad command line as ``PROG: error: WHAT (see PROG --help)``, exit status 2.

    Sub-parsers made by `add_subparsers` are of the same class, so every verb behaves alike.
    """

    def error(self, message):
        sys.stderr.write(f'{self.prog}: error: {message} (see {self.prog} --help)\n')
        sys.exit(2)
