"""The linter tests a ROS 2 package carries (ament_flake8, ament_pep257, ament_copyright), for
every package, over every ``.py`` file in its folder (modules, setup.py, any test/ files); the
same flake8 over scripts/ and tests/, and pydocstyle over scripts/.

The ament linters are not part of this venv, so the checks run the pip-installable tools they
wrap: flake8 (pycodestyle, pyflakes, mccabe; no plugins) and pydocstyle. The copyright check is
written here.

Where the settings live: one place, the ``[flake8]`` and ``[pydocstyle]`` sections of the
repository's ``setup.cfg``. This test passes that file explicitly (``--config``), so it does not
depend on the working directory; a user's ``python -m flake8 ros2_ws/src`` or ``python -m
pydocstyle ros2_ws/src`` run anywhere in the repository finds the same file by discovery (flake8
walks up from the working directory, pydocstyle from each file, and neither stops at a package's
``setup.cfg``, which has no such section). Not in each package's ``setup.cfg``: that would be
eight copies of one convention, and the ROS tools would not read them anyway (ament_flake8 passes
its own configuration file, ament_pep257 its own list of checks; these settings are theirs: 99
columns, and ament_pep257's default convention).
"""
import configparser
import functools
import re
import subprocess
import sys

import pytest

from _infra import PACKAGES, ROOT, SRC

pytestmark = pytest.mark.static     # see pytest.ini

CONFIG = ROOT / 'setup.cfg'

# What ament_copyright asks of an Apache-2.0 file, with this project's holder and year.
HEADER = """\
# Copyright 2026 IASBRR developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.
""".splitlines()


def package_files(pkg: str) -> list[str]:
    """Every ``.py`` file of package ``pkg``, relative to the repository root, sorted."""
    d = SRC / pkg
    return sorted(str(p.relative_to(ROOT)) for p in d.rglob('*.py')
                  if not {'build', 'install', 'log'} & set(p.relative_to(d).parts)
                  and not any(part.endswith('.egg-info') for part in p.parts))


@functools.cache
def tool_version(module: str) -> str:
    """The version line of ``python -m module --version``; fails the test unless the tool ran:
    exit 0, a version on stdout, nothing on stderr. Without this, a tool that is not installed
    (``python -m`` exits 1, stdout empty) would read as a clean run."""
    proc = subprocess.run([sys.executable, '-m', module, '--version'], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() and not proc.stderr, (
        f'{module} does not run here (exit {proc.returncode}): '
        f'{(proc.stderr or proc.stdout).strip()}')
    return proc.stdout.strip().splitlines()[0]


def run_tool(module: str, *args: str) -> str:
    """Stdout of ``python -m module --config setup.cfg args`` run from the repository root; fails
    the test if the tool does not run (`tool_version`), on an exit code other than 0 (clean) or
    1 (violations found), and on anything written to stderr."""
    tool_version(module)
    proc = subprocess.run([sys.executable, '-m', module, f'--config={CONFIG}', *args],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode in (0, 1) and not proc.stderr, \
        f'{module} failed ({proc.returncode}):\n{proc.stderr}'
    return proc.stdout


def check(pkg: str, what: str, failures: list[str]):
    """Fail with one ``file:line: message`` line per violation, if there is any."""
    if failures:
        pytest.fail(f'{pkg}: {len(failures)} {what} violation(s):\n' + '\n'.join(failures),
                    pytrace=False)


def test_settings_are_ament_defaults():
    """The shared settings are ament_flake8's line length and ament_pep257's convention."""
    cfg = configparser.ConfigParser(interpolation=None)
    cfg.read(CONFIG)
    assert cfg['flake8']['max-line-length'] == '99'
    assert set(cfg['pydocstyle']['ignore'].split(',')) == {
        'D100', 'D101', 'D102', 'D103', 'D104', 'D105', 'D106', 'D107', 'D203', 'D212', 'D404'}
    assert re.fullmatch(cfg['pydocstyle']['match'], 'test_x.py')


@pytest.mark.parametrize('pkg', PACKAGES)
def test_flake8(pkg):
    out = run_tool('flake8', '--format=%(path)s:%(row)d: %(code)s %(text)s', *package_files(pkg))
    failures = out.splitlines()
    check(pkg, 'flake8', failures)


def script_files() -> list[str]:
    """Every ``.py`` file under scripts/, relative to the repository root, sorted."""
    scripts = sorted(str(p.relative_to(ROOT)) for p in (ROOT / 'scripts').glob('*.py'))
    assert len(scripts) > 10
    return scripts


@pytest.mark.parametrize('folder', ['scripts', 'tests'])
def test_flake8_scripts_and_tests(folder):
    """The scripts and the tests pass flake8 with the packages' settings."""
    files = script_files() if folder == 'scripts' else sorted(
        str(p.relative_to(ROOT)) for p in (ROOT / 'tests').rglob('*.py'))
    out = run_tool('flake8', '--format=%(path)s:%(row)d: %(code)s %(text)s', *files)
    check(folder, 'flake8', out.splitlines())


def test_flake8_reports_what_it_is_given(tmp_path):
    """The lint run reports violations (an unused import, a long line) in what it is given."""
    bad = tmp_path / 'bad.py'
    bad.write_text('import os\nx = "' + 'a' * 100 + '"\n')
    out = run_tool('flake8', '--format=%(code)s', str(bad))
    assert out.split() == ['F401', 'E501']


# pydocstyle prints two lines per violation: "path:line in <where>:" then "    Dxxx: message".
PYDOCSTYLE_LINE = re.compile(r'^(?P<at>\S+:\d+) (?P<where>.*):\n\s+(?P<msg>D\d+: .*)$',
                             re.MULTILINE)


@pytest.mark.parametrize('pkg', PACKAGES)
def test_pep257(pkg):
    out = run_tool('pydocstyle', *package_files(pkg))
    failures = [f"{m['at']}: {m['msg']} ({m['where']})" for m in PYDOCSTYLE_LINE.finditer(out)]
    assert out.strip() == '' or failures, f'unparsed pydocstyle output:\n{out}'
    check(pkg, 'pydocstyle', failures)


def test_pep257_scripts():
    """The scripts under scripts/ pass pydocstyle with the packages' settings."""
    out = run_tool('pydocstyle', *script_files())
    failures = [f"{m['at']}: {m['msg']} ({m['where']})" for m in PYDOCSTYLE_LINE.finditer(out)]
    assert out.strip() == '' or failures, f'unparsed pydocstyle output:\n{out}'
    check('scripts', 'pydocstyle', failures)


def header_failure(path: str) -> str | None:
    """``path:line: message`` if the file does not start (after a shebang line, if any) with the
    copyright header followed by a blank line, else None."""
    lines = (ROOT / path).read_text().splitlines()
    first = 1 if lines and lines[0].startswith('#!') else 0
    for k, want in enumerate(HEADER + ['']):
        i = first + k
        got = lines[i] if i < len(lines) else None
        if got != want:
            missing = k == 0 and not (got or '').startswith('# Copyright')
            what = 'missing copyright header' if missing else f'expected {want!r}, found {got!r}'
            return f'{path}:{i + 1}: {what}'
    return None


@pytest.mark.parametrize('pkg', PACKAGES)
def test_copyright(pkg):
    failures = [f for f in map(header_failure, package_files(pkg)) if f]
    check(pkg, 'copyright', failures)


def test_no_dead_code():
    """vulture finds no definition the packages and scripts do not use, but the reviewed ones.

    The whitelist says why each entry stays; everything else that only tests use belongs in
    tests/, and what nobody uses goes.
    """
    proc = subprocess.run([sys.executable, '-m', 'vulture', 'ros2_ws/src', 'scripts',
                           'tests/vulture_whitelist.py'],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f'unused code (vulture):\n{proc.stdout}{proc.stderr}'
