"""The ament_python packages are well formed, each package.xml declares exactly what the package
imports, and `colcon build` installs them."""
import ast
import configparser
import os
import shutil
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from _infra import PACKAGES, SRC


# rosdep keys of the Python libraries the packages import (mcap, rosbags, numba, mujoco, av,
# dask and distributed install from requirements.txt here); ROS packages keep their own names.
ROSDEP_KEYS = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
               'matplotlib': 'python3-matplotlib', 'numba': 'python3-numba',
               'mcap': 'python3-mcap', 'rosbags': 'python3-rosbags', 'av': 'python3-av',
               'mujoco': 'python3-mujoco',
               'dask': 'python3-dask', 'distributed': 'python3-distributed'}


def imported_dependencies(pkg: str) -> set[str]:
    """The dependency keys of every top-level module ``pkg``'s modules import, stdlib excluded."""
    names = set()
    for path in (SRC / pkg / pkg).glob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names.add(node.module.split('.')[0])
    names -= set(sys.stdlib_module_names) | {pkg}
    return {ROSDEP_KEYS.get(n, n) for n in names}


@pytest.mark.static
@pytest.mark.parametrize('pkg', PACKAGES)
def test_package_layout(pkg):
    d = SRC / pkg
    root = ET.parse(d / 'package.xml').getroot()
    assert root.tag == 'package' and root.get('format') == '3'
    assert root.findtext('name') == pkg
    assert root.findtext('export/build_type') == 'ament_python'
    exec_deps = {e.text for e in root.findall('exec_depend')}
    assert exec_deps == imported_dependencies(pkg)
    assert 'python3-pytest' in {e.text for e in root.findall('test_depend')}

    assert (d / 'setup.py').is_file()
    cfg = configparser.ConfigParser(interpolation=None)
    cfg.read(d / 'setup.cfg')
    assert cfg['develop']['script_dir'] == f'$base/lib/{pkg}'
    assert cfg['install']['install_scripts'] == f'$base/lib/{pkg}'

    marker = d / 'resource' / pkg
    assert marker.is_file() and marker.stat().st_size == 0
    assert (d / pkg / '__init__.py').is_file()


def test_colcon_build(tmp_path):
    """colcon (from PyPI, in the venv) builds and installs the workspace copy in tmp."""
    src = tmp_path / 'src'
    shutil.copytree(SRC, src, ignore=shutil.ignore_patterns(
        '__pycache__', '*.egg-info', 'build', 'install', 'log'))
    build, install, log = tmp_path / 'build', tmp_path / 'install', tmp_path / 'log'
    colcon = Path(sys.executable).parent / 'colcon'
    assert colcon.exists(), f'{colcon} missing: run scripts/setup.sh'
    t0 = time.monotonic()
    proc = subprocess.run(
        [sys.executable, '-m', 'colcon', '--log-base', str(log), 'build',
         '--base-paths', str(src), '--build-base', str(build), '--install-base', str(install),
         '--event-handlers', 'console_direct-'],
        cwd=tmp_path, capture_output=True, text=True, timeout=300,
        env={**os.environ, 'COLCON_HOME': str(tmp_path / 'colcon_home')},
    )
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    assert time.monotonic() - t0 < 120
    for pkg in PACKAGES:
        assert (install / pkg / 'share' / pkg / 'package.xml').is_file(), pkg
        assert (install / pkg / 'share' / 'ament_index' / 'resource_index' / 'packages'
                / pkg).is_file(), pkg
        assert list((install / pkg / 'lib').glob(f'python3*/site-packages/{pkg}/__init__.py')), pkg
    cfg = install / 'iasbrr_bringup' / 'share' / 'iasbrr_bringup' / 'config'
    assert (cfg / 'fastdds_localhost.xml').is_file()
    for y in (SRC / 'iasbrr_bringup' / 'config' / 'scenarios').glob('*.yaml'):
        assert (cfg / 'scenarios' / y.name).is_file(), y.name
    # the installed dds module finds the installed profile
    site = next((install / 'iasbrr_bringup' / 'lib').glob('python3*/site-packages'))
    out = subprocess.run(
        [sys.executable, '-c',
         'import sys; sys.path.insert(0, sys.argv[1]); import iasbrr_bringup.dds as d; '
         'print(d.__file__); print(d.fastdds_profile_path())', str(site)],
        capture_output=True, text=True, check=True, cwd=tmp_path).stdout.split('\n')
    assert out[0].startswith(str(install)) and out[1] == str(cfg / 'fastdds_localhost.xml')
