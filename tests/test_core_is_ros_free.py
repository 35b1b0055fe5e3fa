"""Core (non-node) modules must not depend on ROS: no rclpy, no *_msgs.

Exempt by name: *_node.py, launcher.py, container.py, recorder.py, ros_*.py. Modules are
discovered from the source tree, so files added later are covered too.
"""
import ast
import subprocess
import sys
from pathlib import Path

import pytest

from _infra import PACKAGES, SRC

pytestmark = pytest.mark.static     # see pytest.ini


def _exempt(path: Path) -> bool:
    n = path.name
    return (n.endswith('_node.py') or n in ('launcher.py', 'container.py', 'recorder.py')
            or n.startswith('ros_'))


def _forbidden(name: str) -> bool:
    top = name.split('.')[0]
    return top == 'rclpy' or top.endswith('_msgs')


def _core_modules():
    for pkg in PACKAGES:
        root = SRC / pkg
        for f in sorted((root / pkg).rglob('*.py')):
            if _exempt(f) or '__pycache__' in f.parts:
                continue
            rel = f.relative_to(root).with_suffix('')
            parts = rel.parts[:-1] if rel.name == '__init__' else rel.parts
            yield pytest.param(f, '.'.join(parts), id=str(f.relative_to(SRC)))


CORE = list(_core_modules())


def test_discovery_finds_modules():
    assert len(CORE) >= len(PACKAGES)


@pytest.mark.parametrize('path,modname', CORE)
def test_ast_has_no_ros_imports(path, modname):
    tree = ast.parse(path.read_text(), filename=str(path))
    bad = []
    for node in ast.walk(tree):  # any nesting level: functions, try blocks, ...
        if isinstance(node, ast.Import):
            bad += [a.name for a in node.names if _forbidden(a.name)]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if _forbidden(node.module):
                bad.append(node.module)
        elif (isinstance(node, ast.Call)
              and getattr(node.func, 'attr', getattr(node.func, 'id', ''))
              in ('import_module', '__import__')):
            if (node.args and isinstance(node.args[0], ast.Constant)
                    and isinstance(node.args[0].value, str)):
                if _forbidden(node.args[0].value):
                    bad.append(node.args[0].value)
    assert not bad, f'{path.name} imports ROS: {bad}'


_GUARD = r'''
import importlib, importlib.abc, sys
class Guard(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        top = name.split('.')[0]
        if top == 'rclpy' or top.endswith('_msgs'):
            raise ImportError('FORBIDDEN ROS import: ' + name)
        return None
sys.meta_path.insert(0, Guard())
try:
    importlib.import_module(sys.argv[1])
except ImportError as e:
    if 'FORBIDDEN ROS import' in str(e):
        print(e); sys.exit(3)
    raise
'''


@pytest.mark.parametrize('path,modname', CORE)
def test_import_with_ros_blocked(path, modname):
    """Import the module in a fresh interpreter whose meta_path refuses rclpy/*_msgs."""
    proc = subprocess.run([sys.executable, '-c', _GUARD, modname],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode != 3, f'{modname} imports ROS at import time: {proc.stdout.strip()}'
    assert proc.returncode == 0, (f'{modname} failed to import (not ROS-related):\n'
                                  f'{proc.stderr[-3000:]}')
