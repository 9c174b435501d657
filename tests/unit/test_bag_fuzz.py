"""
Bag fuzz (issue 16.6, the bag part): generated corruptions of a small recorded move (truncated,
bits flipped, byte ranges spliced in, moved or overwritten) through ``bag info``, ``export``,
``plot`` and ``recover`` in-process — the suite's own file, the same move written as rosbag2
writes by default (no CRCs, no compression), and a bag directory's ``metadata.yaml`` — each
asserting:

- no exception escapes the verb (no traceback) and the exit code is 0 or 1;
- each run ends within :data:`BOUND_S` (SIGALRM; a hang fails the example);
- the input file is unchanged (SHA-256 before and after);
- no silently wrong answer: after bit flips (the file keeps its size) a verb that exits 0
  gives exactly the clean bag's answer (info's counts and times, export's CSV files), because
  every byte of a file this suite writes is under a CRC (chunks, data section, summary) —
  unless ``bag info`` says the file is cut short (a flipped length plus a flipped closing
  magic look like a crash: the file is read up to there and reported NOT FINISHED).

Fixed seed (``derandomize``), no example database; ``PR_ROBOT_FUZZ_EXAMPLES`` (default 25 per
verb, ~15 s for the file) sets the examples per verb for a longer run::

    PR_ROBOT_FUZZ_EXAMPLES=500 .venv/bin/python -m pytest -q tests/unit/test_bag_fuzz.py

``bag play`` runs in-process too, on this run's isolated ROS domain (``tests/conftest.py``),
at ``--rate 1000`` (the 3 s move plays in milliseconds), with fewer examples
(:data:`PLAY_EXAMPLES`: each one starts and ends rclpy, ~0.3 s); after flips an exit 0 plays
exactly the clean bag's message count.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
from pathlib import Path
import signal
import sys
from types import SimpleNamespace

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
import numpy as np
from pr_robot_bringup.cli import main as cli_main
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import bagsynth  # noqa: E402

EXAMPLES = int(os.environ.get('PR_ROBOT_FUZZ_EXAMPLES', '25'))
BOUND_S = 30
FUZZ = settings(max_examples=EXAMPLES, derandomize=True, database=None, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])
PLAY_EXAMPLES = max(5, EXAMPLES // 2)
PLAY_FUZZ = settings(FUZZ, max_examples=PLAY_EXAMPLES)


def _fake_move(n: int = 300, dt: float = 0.01) -> SimpleNamespace:
    """A move shaped like the offline simulator's result (no simulation: milliseconds)."""
    t = np.arange(n) * dt
    stage = np.where(t < 1.0, 1, np.where(t < 2.5, 3, 5))
    q1 = np.tanh(t - 1.0)
    q2 = 0.5 * np.sin(t)
    x = np.stack([q1, q2, np.gradient(q1, dt), np.gradient(q2, dt)], axis=1)
    plan = SimpleNamespace(success=True, reason='', b1=0.5, b2=-0.5, tm=0.5, tf=1.5, cost=1e-6,
                           evaluations=100, generations=10, wall_s=0.1, q2_goal=0.7, seed=0)
    return SimpleNamespace(t=t, x=x, tau1=np.cos(t), stage=stage, target=(0.0, 0.7),
                           q2_goal=0.7, plan=plan, case='case1')


@pytest.fixture(scope='module')
def clean(tmp_path_factory):
    """The clean bag's bytes and its verbs' answers."""
    root = tmp_path_factory.mktemp('fuzz')
    path = root / 'move.mcap'
    bagsynth.write_move_bag(path, _fake_move(), chunk_size=4096)
    code, out, _ = _verb('info', str(path), '--json')
    assert code == 0
    info = _info_key(json.loads(out))
    assert info['message_count'] > 600 and info['chunk_count'] > 5
    code, _, _ = _verb('export', str(path), '--csv', str(root / 'csv'))
    assert code == 0
    csv = {p.name: p.read_bytes() for p in (root / 'csv').iterdir()}
    # the first plot of a process imports matplotlib and builds its font cache (21 s once at
    # load 23): done here, so the time bound of an example is about its data
    code, _, err = _verb('plot', str(path), '-o', str(root / 'clean.png'))
    assert code == 0, err
    return Clean(data=path.read_bytes(), info=info, csv=csv)


@pytest.fixture(scope='module')
def plain(tmp_path_factory):
    """The same move as rosbag2 writes it by default: no CRCs at all, no compression (a flip
    in message data cannot be detected there; the verbs must still not crash)."""
    import mcap.writer

    from pr_robot_bag import writer as bag_writer

    root = tmp_path_factory.mktemp('fuzz_plain')
    path = root / 'plain.mcap'

    def no_crc(*args, **kwargs):
        return mcap.writer.Writer(*args, **{**kwargs, 'enable_crcs': False,
                                            'enable_data_crcs': False})
    old = bag_writer.Writer
    bag_writer.Writer = no_crc
    try:
        bagsynth.write_move_bag(path, _fake_move(), chunk_size=4096, compression='')
    finally:
        bag_writer.Writer = old
    assert _verb('info', str(path))[0] == 0
    return Clean(data=path.read_bytes())


@pytest.fixture(scope='module')
def directory(tmp_path_factory):
    """A bag directory: its metadata.yaml is what gets damaged."""
    root = tmp_path_factory.mktemp('fuzz_dir')
    bagsynth.write_move_bag(root / 'move', _fake_move(), chunk_size=4096)
    return Clean(data=(root / 'move' / 'metadata.yaml').read_bytes(),
                 mcap=(root / 'move' / 'move_0.mcap').read_bytes())


class Clean(dict):
    """The clean bag (a dict with a short repr: failure reports stay readable)."""

    def __repr__(self) -> str:
        return f'<clean bag, {len(self["data"])} bytes>'


def _info_key(info: dict) -> dict:
    return {k: info[k] for k in ('message_count', 'chunk_count', 'start_ns', 'end_ns',
                                 'topics', 'metadata')}


class Hang(Exception):
    pass


def _alarm(signum, frame):
    raise Hang(f'verb ran past {BOUND_S} s')


def _verb(*argv: str) -> tuple[int, str, str]:
    """Run ``pr-robot bag ARGV`` in-process: (exit code, stdout, stderr); a hang raises."""
    out, err = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(BOUND_S)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = cli_main(['bag', *argv])
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    return code, out.getvalue(), err.getvalue()


# -- corruptions ------------------------------------------------------------------------------

@st.composite
def corruption(draw, size: int):
    """``(kind, function bytes -> bytes)``: truncate, flip bits, splice."""
    kind = draw(st.sampled_from(['truncate', 'flip', 'splice']))
    if kind == 'truncate':
        cut = draw(st.integers(0, size - 1))
        return kind, lambda b: b[:cut]
    if kind == 'flip':
        bits = draw(st.lists(st.integers(0, 8 * size - 1), min_size=1, max_size=10))

        def flip(b: bytes) -> bytes:
            a = bytearray(b)
            for bit in bits:
                a[bit // 8] ^= 1 << (bit % 8)
            return bytes(a)
        return kind, flip
    mode = draw(st.sampled_from(['insert', 'overwrite', 'move']))
    at = draw(st.integers(0, size - 1))
    if mode == 'insert':
        junk = draw(st.binary(min_size=1, max_size=64))
        return f'splice-{mode}', lambda b: b[:at] + junk + b[at:]
    src = draw(st.integers(0, size - 1))
    n = draw(st.integers(1, 4096))
    if mode == 'overwrite':   # a run of the file's own bytes over another part
        return f'splice-{mode}', lambda b: b[:at] + b[src:src + n] + b[at + n:]
    return f'splice-{mode}', lambda b: (b[:src] + b[src + n:])[:at] + b[src:src + n] + \
        (b[:src] + b[src + n:])[at:]


def _damaged(tmp_path: Path, clean: dict, data, *outputs: str) -> tuple[Path, str, str]:
    """Write a drawn corruption of the clean bag; ``(path, kind, its SHA-256)``. The named
    outputs of an earlier example are removed."""
    kind, fn = data.draw(corruption(len(clean['data'])))
    for name in outputs:
        (tmp_path / name).unlink(missing_ok=True)
    path = tmp_path / 'bad.mcap'
    path.write_bytes(fn(clean['data']))
    return path, kind, hashlib.sha256(path.read_bytes()).hexdigest()


def _finished(path: Path) -> bool:
    """False if ``bag info`` reports the file as cut short (flips that hit a record length
    and the closing magic make a file look like a crashed one: read, and said to be
    NOT FINISHED, not silently wrong)."""
    code, out, _ = _verb('info', str(path), '--json')
    return code == 0 and json.loads(out).get('complete', True)


def _check(code: int, err: str, path: Path, digest: str) -> None:
    assert 'Traceback' not in err, err
    assert code in (0, 1), (code, err)
    if code == 1:
        assert len(err.strip().splitlines()) == 1, err
    assert hashlib.sha256(path.read_bytes()).hexdigest() == digest   # input unchanged


@FUZZ
@given(data=st.data())
def test_info(clean, tmp_path, data):
    path, kind, digest = _damaged(tmp_path, clean, data)
    code, out, err = _verb('info', str(path), '--json')
    _check(code, err, path, digest)
    if code == 0 and kind == 'flip' and _finished(path):
        assert _info_key(json.loads(out)) == clean['info']


@FUZZ
@given(data=st.data())
def test_export(clean, tmp_path, data):
    path, kind, digest = _damaged(tmp_path, clean, data)
    out_dir = tmp_path / 'csv'
    code, _, err = _verb('export', str(path), '--csv', str(out_dir), '--overwrite')
    _check(code, err, path, digest)
    if code == 0 and kind == 'flip' and _finished(path):
        assert {p.name: p.read_bytes() for p in out_dir.iterdir()} == clean['csv']


@pytest.mark.parametrize('verb', ['plot', 'recover'])
@FUZZ
@given(data=st.data())
def test_plot_and_recover(clean, tmp_path, data, verb):
    name = 'fig.png' if verb == 'plot' else 'rec.mcap'
    path, _, digest = _damaged(tmp_path, clean, data, name)
    code, _, err = _verb(verb, str(path), '-o', str(tmp_path / name))
    _check(code, err, path, digest)
    assert (tmp_path / name).exists() == (code == 0)   # nothing half-written on a failure
    if code == 0 and verb == 'recover':   # what recover writes is a clean bag
        code, _, err = _verb('info', str(tmp_path / name))
        assert code == 0, err


@FUZZ
@given(data=st.data())
def test_bags_without_crcs(plain, tmp_path, data):
    path, _, digest = _damaged(tmp_path, plain, data)
    for argv in (['info', str(path)], ['export', str(path), '--csv', str(tmp_path / 'csv'),
                                       '--overwrite'],
                 ['recover', str(path), '-o', str(tmp_path / 'r.mcap'), '--overwrite']):
        code, _, err = _verb(*argv)
        _check(code, err, path, digest)


@FUZZ
@given(data=st.data())
def test_damaged_metadata_yaml(directory, tmp_path, data):
    kind, fn = data.draw(corruption(len(directory['data'])))
    bag = tmp_path / 'move'
    bag.mkdir(exist_ok=True)
    (bag / 'move_0.mcap').write_bytes(directory['mcap'])
    meta = bag / 'metadata.yaml'
    meta.write_bytes(fn(directory['data']))
    digest = hashlib.sha256(meta.read_bytes()).hexdigest()
    for argv in (['info', str(bag)], ['export', str(bag), '--csv', str(tmp_path / 'csv'),
                                      '--overwrite']):
        code, _, err = _verb(*argv)
        _check(code, err, meta, digest)


def _played(out: str) -> int:
    """The message count of play's 'played N messages (play 1)' line."""
    lines = [line for line in out.splitlines() if line.startswith('played ')]
    assert len(lines) == 1, out
    return int(lines[0].split()[1])


@pytest.fixture(scope='module')
def clean_play(clean, tmp_path_factory):
    """What the clean bag plays (its message count)."""
    path = tmp_path_factory.mktemp('fuzz_play') / 'move.mcap'
    path.write_bytes(clean['data'])
    code, out, err = _verb('play', str(path), '--rate', '1000')
    assert code == 0, err
    n = _played(out)
    assert n == clean['info']['message_count'], (n, out)
    return n


@PLAY_FUZZ
@given(data=st.data())
def test_play(clean, clean_play, tmp_path, data):
    path, kind, digest = _damaged(tmp_path, clean, data)
    code, out, err = _verb('play', str(path), '--rate', '1000')
    _check(code, err, path, digest)
    if code == 0 and kind == 'flip' and _finished(path):
        assert _played(out) == clean_play
