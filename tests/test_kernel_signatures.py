"""No function of the packages takes more than 8 parameters.

The numba kernels take a few named bundles (`iasbrr_control.bundles`, `iasbrr_sim.plant`,
`obstacle_field.potential.FieldState`, `iasbrr_bringup.inprocess`) instead of walls of positional
arrays; this walks every function, method and lambda of every package module with `ast` and
counts all its parameters (``self`` and ``cls``, ``*args`` and ``**kwargs`` included).
"""

import ast

import pytest

from _infra import PACKAGES, SRC

pytestmark = pytest.mark.static     # see pytest.ini

MAX_PARAMETERS = 8


def _parameters(node) -> int:
    a = node.args
    return (len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs) + (a.vararg is not None)
            + (a.kwarg is not None))


def _functions(path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            yield getattr(node, "name", "<lambda>"), node.lineno, _parameters(node)


def _modules(package):
    return sorted((SRC / package).rglob("*.py"))


def test_the_walk_sees_the_kernels():
    """The check reads the files it means to: the kernels are there, and counted right."""
    seen = {name: count for path in _modules("iasbrr_control") + _modules("iasbrr_bringup")
            for name, _, count in _functions(path)}
    assert seen["robot_law"] == 6 and seen["team_control"] == 4 and seen["_run_chunk"] == 8
    assert _parameters(ast.parse("def f(a, /, b, *c, d, **e): pass").body[0]) == 5


@pytest.mark.parametrize("package", PACKAGES)
def test_no_function_takes_more_than_eight_parameters(package):
    offenders = [f"{path.relative_to(SRC)}:{line} {name} ({count} parameters)"
                 for path in _modules(package) for name, line, count in _functions(path)
                 if count > MAX_PARAMETERS]
    assert not offenders, "bundle the arguments (iasbrr_control.bundles):\n" + "\n".join(
        offenders)
