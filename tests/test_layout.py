"""The package layout reads like the architecture: imports point one way.

Every import of every package module is read from the source (function-level and guarded
imports too, so none can hide a cycle), and both the module graph and the package graph must
be acyclic. The packages form the layers of `LAYERS`: a package imports only packages of lower
layers (docs/design.md, "Layout").
"""
import ast
from graphlib import CycleError, TopologicalSorter

import pytest

from _infra import PACKAGES, SRC

pytestmark = pytest.mark.static     # see pytest.ini

# Lowest first; a package may import the packages of the layers below its own.
LAYERS = (
    ("iasbrr_common",),                                           # wire contract, node runtime
    ("iasbrr_sim", "formation_leader", "obstacle_field"),         # plant, leader, field
    ("iasbrr_control", "iasbrr_recording"),                       # control laws; the bag
    ("iasbrr_bringup",),                                          # one run
    ("iasbrr_studies",),                                          # many runs
)


def _modules() -> dict[str, ast.Module]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((SRC / pkg / pkg).glob("*.py")):
            name = pkg if path.stem == "__init__" else f"{pkg}.{path.stem}"
            out[name] = ast.parse(path.read_text(), filename=str(path))
    return out


MODULES = _modules()


def _imports(name: str, tree: ast.Module) -> set[str]:
    """The package modules ``name`` imports anywhere in its source."""
    pkg = name.split(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = pkg if node.level else ""
            module = ".".join(p for p in (base, node.module) if p)
            targets = [module] + [f"{module}.{a.name}" for a in node.names]
        else:
            continue
        found |= {t for t in targets if t in MODULES and t != name}
    return found


GRAPH = {name: _imports(name, tree) for name, tree in MODULES.items()}


def test_the_layers_name_every_package_once():
    assert sorted(p for layer in LAYERS for p in layer) == sorted(PACKAGES)


def test_no_module_import_cycle():
    try:
        tuple(TopologicalSorter(GRAPH).static_order())
    except CycleError as exc:
        pytest.fail(f"import cycle: {' -> '.join(exc.args[1])}")


@pytest.mark.parametrize("pkg", PACKAGES)
def test_a_package_imports_only_lower_layers(pkg):
    layer = {p: i for i, ps in enumerate(LAYERS) for p in ps}
    upward = sorted(f"{m} -> {t}" for m, targets in GRAPH.items() if m.split(".")[0] == pkg
                    for t in targets
                    if t.split(".")[0] != pkg and layer[t.split(".")[0]] >= layer[pkg])
    assert not upward, upward


def test_the_walk_sees_function_level_imports():
    """The analysis imports the plant model inside a function: the graph has that edge."""
    assert "iasbrr_sim.model" in GRAPH["iasbrr_studies.analysis"]
