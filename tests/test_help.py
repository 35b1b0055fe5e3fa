"""Every option of every script has help text, and --help lists the shipped scenarios and the
controllers."""

import argparse
import runpy
import subprocess
import sys

import pytest

from _infra import ROOT

pytestmark = pytest.mark.static     # see pytest.ini

SCRIPTS = sorted(p for p in (ROOT / "scripts").glob("*.py") if p.name != "numba_cache_env.py")


def _parser_of(script, monkeypatch) -> argparse.ArgumentParser:
    """The parser a script builds: run it with --help, stop at parse_args."""
    seen = []

    def capture(self, *args, **kwargs):
        seen.append(self)
        raise SystemExit(0)

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", capture)
    monkeypatch.setattr(sys, "argv", [str(script), "--help"])
    with pytest.raises(SystemExit):
        runpy.run_path(str(script), run_name="__main__")
    assert seen, f"{script.name} builds no argparse parser"
    return seen[0]


@pytest.mark.parametrize("script", SCRIPTS, ids=[p.name for p in SCRIPTS])
def test_every_option_has_help(script, monkeypatch):
    parser = _parser_of(script, monkeypatch)
    missing = [a.dest for a in parser._actions
               if not isinstance(a, argparse._HelpAction) and not (a.help or "").strip()]
    assert not missing, f"{script.name}: options without help: {missing}"
    assert parser.description


@pytest.mark.parametrize("name", ["simulate.py", "launch_formation.py"])
def test_help_lists_the_shipped_scenarios_and_controllers(name):
    from iasbrr_bringup.scenario import shipped_scenarios
    from iasbrr_control.laws import CONTROLLERS
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / name), "--help"],
                         capture_output=True, text=True, timeout=120).stdout
    for item in list(shipped_scenarios()) + list(CONTROLLERS):
        assert item in out, f"{name} --help does not name {item}"
    assert "run folder" in out if name == "launch_formation.py" else "timeseries.npz" in out
