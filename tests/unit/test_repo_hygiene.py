"""Meta-test: no tracked file holds an absolute path of this machine or checkout (git grep)."""

import os
from pathlib import Path
import shutil
import subprocess

import pytest

ROOT = Path(__file__).resolve().parents[2]


def machine_paths() -> list[str]:
    """Absolute paths that only exist on this machine: the checkout, its venv, home, workplace."""
    paths = {str(ROOT), str(ROOT / '.venv')}
    home = os.path.expanduser('~')
    if home not in ('', '/'):
        paths.add(home.rstrip('/') + '/')
    # The session workplace's own locations, spelled in pieces so this file does not match itself.
    paths.update('/' + p for p in ('work' + '/main', 'work' + '/shared', 'tmp' + '/corevenv'))
    return sorted(paths)


def git_grep(needle: str) -> list[str]:
    out = subprocess.run(['git', 'grep', '-n', '-I', '-F', '-e', needle], cwd=ROOT,
                         capture_output=True, text=True)
    assert out.returncode in (0, 1), out.stderr  # 1 = no match
    return out.stdout.splitlines()


def test_checkout_is_a_git_work_tree():
    assert shutil.which('git'), 'git is needed for this test'
    out = subprocess.run(['git', 'ls-files', 'Makefile', 'constraints.txt'], cwd=ROOT,
                         capture_output=True, text=True, check=True)
    assert out.stdout.split() == ['Makefile', 'constraints.txt']


@pytest.mark.parametrize('needle', machine_paths())
def test_no_absolute_machine_path_in_tracked_files(needle):
    assert git_grep(needle) == []


def test_git_grep_would_find_a_planted_path(tmp_path):
    """The check itself works: a file holding the checkout path is found by the same git grep."""
    repo = tmp_path / 'repo'
    repo.mkdir()
    subprocess.run(['git', 'init', '-q'], cwd=repo, check=True)
    (repo / 'f.txt').write_text(f'python = "{ROOT}/.venv/bin/python"\n')
    subprocess.run(['git', 'add', 'f.txt'], cwd=repo, check=True)
    out = subprocess.run(['git', 'grep', '-n', '-I', '-F', '-e', str(ROOT)], cwd=repo,
                         capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.startswith('f.txt:1:')
