"""`needle run / analyze / replay / scenarios` argument errors, as a user meets them.

Every refusal here happens before anything starts: exit status 2, a message naming the value,
and no bag folder (or staging folder) left behind.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from needle_bringup.scenario import list_scenarios, load_scenario

NEEDLE = str(Path(sys.executable).with_name('needle'))


def needle(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [NEEDLE, *args], cwd=cwd, capture_output=True, text=True, timeout=60, check=False
    )


def _nothing_created(folder: Path) -> None:
    assert not (folder / 'bags').exists()
    assert list(folder.iterdir()) == [] or all(p.suffix == '.yaml' for p in folder.iterdir())


def test_unknown_scenario_exits_2_with_the_list(tmp_path):
    out = needle('run', 'nope', cwd=tmp_path)
    assert out.returncode == 2, out.stdout + out.stderr
    text = ' '.join((out.stdout + out.stderr).split())  # rich wraps long lines
    assert "unknown scenario 'nope'" in text
    for name in list_scenarios():
        assert name in text
    _nothing_created(tmp_path)


@pytest.mark.parametrize('rate', ['0', 'foo', '-2', 'nan'])
def test_bad_rate_exits_2_naming_it(tmp_path, rate):
    out = needle('run', '--rate', rate, cwd=tmp_path)
    assert out.returncode == 2
    assert f"got '{rate}'" in out.stderr
    _nothing_created(tmp_path)


def test_bad_seed_and_timeout_exit_2(tmp_path):
    out = needle('run', '--seed', '-1', cwd=tmp_path)
    assert out.returncode == 2 and 'seed' in out.stderr
    out = needle('run', '--timeout', '0', cwd=tmp_path)
    assert out.returncode == 2 and 'must be > 0' in out.stderr
    _nothing_created(tmp_path)


def test_invalid_scenario_file_exits_2_before_anything_starts(tmp_path):
    doc = yaml.safe_load(Path(load_scenario('fallahi_case1').source).read_text())
    doc['needle_plant']['ros__parameters']['curvature_per_m'] = -2.5
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(doc))
    out = needle('run', str(path), '--bag', str(tmp_path / 'bag'), cwd=tmp_path)
    assert out.returncode == 2
    text = ' '.join(out.stdout.split())
    assert 'curvature_per_m' in text and '-2.5' in text
    assert not (tmp_path / 'bag').exists()
    assert not (tmp_path / '.bag.report').exists()


def test_existing_bag_folder_is_refused(tmp_path):
    (tmp_path / 'bag').mkdir()
    out = needle('run', 'rucker_phantom', '--bag', str(tmp_path / 'bag'), cwd=tmp_path)
    assert out.returncode == 2
    assert 'already exists' in ' '.join(out.stdout.split())
    assert list((tmp_path / 'bag').iterdir()) == []


def test_scenarios_lists_names_and_descriptions(tmp_path):
    out = needle('scenarios', cwd=tmp_path)
    assert out.returncode == 0
    for name in list_scenarios():
        assert name in out.stdout
    assert '(default)' in out.stdout


def test_analyze_and_replay_refuse_a_missing_bag(tmp_path):
    out = needle('analyze', str(tmp_path / 'missing'), cwd=tmp_path)
    assert out.returncode == 2 and 'does not exist' in ' '.join(out.stdout.split())
    out = needle('replay', str(tmp_path / 'missing'), cwd=tmp_path)
    assert out.returncode == 2 and 'does not exist' in ' '.join(out.stdout.split())
    out = needle('replay', str(tmp_path), '--rate', '0', cwd=tmp_path)
    assert out.returncode == 2 and 'rate must be > 0' in out.stderr


def test_help_explains_the_graph_verbs(tmp_path):
    out = needle('--help', cwd=tmp_path)
    for verb in ('run', 'analyze', 'replay', 'scenarios', 'study'):
        assert verb in out.stdout
    out = needle('run', '--help', cwd=tmp_path)
    assert out.returncode == 0
    for option in ('--rate', '--seed', '--bag', '--json', '--no-plots', '--timeout'):
        assert option in out.stdout
    assert 'Exit status' in out.stdout
