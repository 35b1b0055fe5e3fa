"""Replays the regression cases in tests/regressions/: failing examples of the property tests,
saved by scripts/fuzz.py (or by hand, from an issue), each run through its test's body as it
was drawn, under the same memory guard as the property tests."""

import importlib

import pytest

from _infra import REGRESSIONS, load_regression

CASES = sorted(REGRESSIONS.glob('*.yaml'))


@pytest.mark.parametrize('path', CASES, ids=[p.stem for p in CASES])
def test_regression_case(path, memory_guard):
    module, test, kwargs = load_regression(path)
    body = getattr(importlib.import_module(module), test).hypothesis.inner_test
    body(**kwargs)
