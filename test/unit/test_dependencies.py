"""
One direction of dependency: `robot_emulator` may import `dob_control`, never the reverse.

The analysis reads what the emulator had from the recordings' metadata (docs/reference.md §6),
so `dob_control` stays usable against a real robot without the emulator package. Checked by
scanning the sources (every import statement, also those inside functions), not by importing.
"""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2] / 'dob_control'


def _imported_modules(path: Path):
    tree = ast.parse(path.read_text(encoding='utf-8'), str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.lineno, node.module
        elif (isinstance(node, ast.Call) and getattr(node.func, 'attr', getattr(
                node.func, 'id', None)) in ('import_module', '__import__') and node.args
                and isinstance(node.args[0], ast.Constant)
                and isinstance(node.args[0].value, str)):
            yield node.lineno, node.args[0].value


def test_no_module_under_dob_control_imports_robot_emulator():
    sources = sorted(ROOT.rglob('*.py'))
    assert len(sources) > 20
    bad = [f'{p.relative_to(ROOT.parent)}:{line}: {name}' for p in sources
           for line, name in _imported_modules(p)
           if name == 'robot_emulator' or name.startswith('robot_emulator.')]
    assert not bad, 'dob_control must not import robot_emulator:\n' + '\n'.join(bad)
