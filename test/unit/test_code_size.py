"""
Every module under 400 lines and every function under 60, tables of data aside.

A module or function that grows past these holds more than one concept (issue 20); the
numbers are lines of the file, docstrings and comments included, as an editor shows them.
A table of data (a module-level assignment of ten lines or more: a parameter table, a list
of cases) does not count towards its module's length.
"""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ('dob_control', 'robot_emulator')
MODULE_LINES = 400
FUNCTION_LINES = 60


def _modules():
    for pkg in PACKAGES:
        yield from sorted((ROOT / pkg).rglob('*.py'))


def _table_lines(tree) -> int:
    """Lines of module-level assignments of ten lines or more (tables of data: rows, cases)."""
    n = 0
    for node in tree.body:
        if isinstance(node, (ast.Assign, ast.AnnAssign)) and node.value is not None:
            lines = node.end_lineno - node.lineno + 1
            if lines >= 10:
                n += lines
    return n


def test_no_module_over_400_lines():
    long = []
    for path in _modules():
        text = path.read_text()
        lines = text.count('\n') - _table_lines(ast.parse(text))
        if lines > MODULE_LINES:
            long.append(f'{path.relative_to(ROOT)}: {lines} lines')
    assert long == []


def test_no_function_over_60_lines():
    long = []
    for path in _modules():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > FUNCTION_LINES:
                    long.append(f'{path.relative_to(ROOT)}:{node.lineno} {node.name}: {n} lines')
    assert long == []
