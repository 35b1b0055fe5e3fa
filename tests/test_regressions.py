"""Replays the regression cases in tests/regressions/: failing examples of the property tests,
saved by scripts/fuzz.py (or by hand, from an issue), each run through its test's body as it
was drawn, under the same memory guard as the property tests."""

import importlib
import os

import pytest

from _infra import PROFILE_ENV, REGRESSIONS, load_regression

CASES = sorted(REGRESSIONS.glob('*.yaml'))


@pytest.mark.parametrize('path', CASES, ids=[p.stem for p in CASES])
def test_regression_case(path, memory_guard):
    module, test, kwargs = load_regression(path)
    body = getattr(importlib.import_module(module), test).hypothesis.inner_test
    body(**kwargs)


def _property_tests():
    for path in sorted(REGRESSIONS.parent.glob('test_*.py')):
        if 'hypothesis' not in path.read_text():
            continue
        module = importlib.import_module(path.stem)
        for name in dir(module):
            test = getattr(module, name)
            if name.startswith('test_') and getattr(test, 'is_hypothesis_test', False):
                yield f'{path.stem}::{name}', test


def test_every_property_test_runs_the_fixed_suite_profile():
    """Same examples everywhere (derandomised, no database), never shrinking, a deadline per
    example: no test's own settings undo the profile of tests/conftest.py."""
    import hypothesis
    if os.environ.get(PROFILE_ENV) == 'fuzz':
        pytest.skip('the fuzz profile draws random examples by design')
    tests = list(_property_tests())
    assert tests
    for name, test in tests:
        s = test._hypothesis_internal_use_settings
        assert s.derandomize and s.database is None, name
        assert hypothesis.Phase.shrink not in s.phases, name
        assert s.deadline is not None, name
