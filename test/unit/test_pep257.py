"""Docstrings checked as ament_python packages check them (ament_pep257, ament's convention)."""
from pathlib import Path

from ament_pep257.main import main
import pytest

ROOT = Path(__file__).resolve().parents[2]
PATHS = ['dob_control', 'robot_emulator', 'test', 'bench', 'setup.py']


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257(monkeypatch):
    monkeypatch.chdir(ROOT)
    assert main(argv=PATHS) == 0, 'pep257 errors (listed above)'
