"""Interop with rosbag2 bags through code nobody here wrote (issue 14 item 4); no rclpy.

(a) The suite's own bags (directory and single file) are opened by the independent ``rosbags``
    library as rosbag2 bags, and every message is deserialised by it, ``pr_robot_msgs`` types
    included (registered from the bag's own message definitions).
(b) Bags written by ``rosbags``' rosbag2 writer (metadata versions 8 and 9, MCAP and sqlite3,
    zstd chunk compression, zstd file compression) are read by every ``pr-robot bag`` verb's
    code: info, export, plot arrays, recover, play's topic/QoS selection.
(c) rosbag2's own MCAP test bags (``tests/fixtures/rosbag2/README.md``) through every verb as a
    process: no traceback, exit 0 or a one-line error.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from pr_robot_bag import bag as bag_mod
from pr_robot_bag import export as bag_export
from pr_robot_bag import info as bag_info
from pr_robot_bag import reader as bag_reader
from pr_robot_bag import recover as bag_recover

# rosbags is a dev requirement, installed by make setup: missing = an import error, a failure
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, Writer  # noqa: E402
from rosbags.rosbag2.writer import StoragePlugin  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope='module')
def move(tmp_path_factory):
    """One move written by BagWriter as a bag directory and as a single file."""
    import bagsynth

    root = tmp_path_factory.mktemp('interop')
    res = bagsynth.write_move_bag(root / 'move', case='case1', seed=0, every=25)
    bagsynth.write_move_bag(root / 'move.mcap', result=res['result'], case='case1', seed=0,
                            every=25)
    return {'dir': root / 'move', 'file': root / 'move.mcap', 'counts': res['counts'],
            'synth': res}


def _rosbags_read(path: Path):
    """Every message of ``path`` deserialised by rosbags, types from the bag's definitions."""
    store = get_typestore(Stores.EMPTY)
    out = []
    with Reader(path) as reader:
        for conn in reader.connections:
            assert conn.msgdef is not None and conn.msgdef.data, conn.topic
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        for conn, t_ns, raw in reader.messages():
            out.append((conn.topic, conn.msgtype, t_ns, store.deserialize_cdr(raw, conn.msgtype)))
        facts = {'message_count': reader.message_count, 'connections': list(reader.connections),
                 'ros_distro': reader.ros_distro, 'duration': reader.duration}
        return out, facts


@pytest.mark.parametrize('kind', ['dir', 'file'])
def test_a_rosbags_reads_and_deserialises_our_bags(move, kind):
    got, reader = _rosbags_read(move[kind])
    assert reader['message_count'] == sum(move['counts'].values()) == len(got)
    counts: dict[str, int] = {}
    for topic, _, _, _ in got:
        counts[topic] = counts.get(topic, 0) + 1
    assert counts == move['counts']
    mine = list(bag_reader.decode_messages(move[kind]))
    assert [(m.topic, m.log_time_ns) for m in mine] == [(t, ns) for t, _, ns, _ in got]
    res = move['synth']['result']
    idx = np.asarray(move['synth']['samples'])
    js = [m for t, _, _, m in got if t == '/joint_states']
    assert np.array_equal([list(m.position) + list(m.velocity) for m in js],
                          np.asarray(res.x)[idx])
    status = [m for t, ty, _, m in got if ty == 'pr_robot_msgs/msg/ControllerStatus']
    assert status and status[-1].stage_name == 'STAGE_DONE'
    assert status[-1].STAGE_DONE == 5  # constants come from the bag's definition
    plan = [m for t, ty, _, m in got if ty == 'pr_robot_msgs/msg/Plan']
    assert len(plan) == 1 and plan[0].success and plan[0].tf == pytest.approx(res.plan.tf)
    if kind == 'dir':
        # metadata.yaml: rosbags took the distro, the v9 QoS and the type hash from it; a
        # plain YAML reader (PyYAML) sees rosbag2's layout and custom_data
        assert reader['ros_distro'] == 'jazzy'
        import yaml

        doc = yaml.safe_load((move['dir'] / 'metadata.yaml').read_text())
        meta = doc['rosbag2_bagfile_information']
        assert meta['version'] == 9 and meta['relative_file_paths'] == ['move_0.mcap']
        assert meta['custom_data'] == {'case': 'case1', 'seed': '0',
                                       'source': 'offline simulator'}
        assert meta['files'][0]['message_count'] == reader['message_count']
        conn = next(c for c in reader['connections'] if c.topic == '/joint_states')
        assert conn.digest.startswith('RIHS01_')
        assert conn.ext.offered_qos_profiles[0].reliability.name == 'RELIABLE'


# ---------------------------------------------------------------------------------------------
# (b) bags written by rosbags' rosbag2 writer
# ---------------------------------------------------------------------------------------------

VARIANTS = {
    'v9_mcap': (9, StoragePlugin.MCAP, None),
    'v8_mcap': (8, StoragePlugin.MCAP, None),
    'v9_mcap_zstd_chunks': (9, StoragePlugin.MCAP, CompressionMode.STORAGE),
    'v9_mcap_zstd_file': (9, StoragePlugin.MCAP, CompressionMode.FILE),
    'v8_sqlite3': (8, StoragePlugin.SQLITE3, None),
    'v9_sqlite3': (9, StoragePlugin.SQLITE3, None),
}


def _rewrite_with_rosbags(src: Path, dst: Path, version: int, storage, compression) -> None:
    """Copy every message of ``src`` into a new bag written by rosbags, CDR re-serialised."""
    store = get_typestore(Stores.EMPTY)
    writer = Writer(dst, version=version, storage_plugin=storage)
    if compression is not None:
        writer.set_compression(compression, CompressionFormat.ZSTD)
    writer.set_custom_data('case', 'case1')
    writer.open()
    try:
        with Reader(src) as reader:
            conns = {}
            for c in reader.connections:
                store.register(get_types_from_msg(c.msgdef.data, c.msgtype))
                conns[c.id] = writer.add_connection(
                    c.topic, c.msgtype, typestore=store,
                    offered_qos_profiles=c.ext.offered_qos_profiles)
            for c, t_ns, raw in reader.messages():
                msg = store.deserialize_cdr(raw, c.msgtype)
                writer.write(conns[c.id], t_ns, store.serialize_cdr(msg, c.msgtype))
    finally:
        writer.close()


@pytest.fixture(scope='module')
def foreign(move, tmp_path_factory):
    root = tmp_path_factory.mktemp('rosbags_written')
    out = {}
    for name, (version, storage, compression) in VARIANTS.items():
        _rewrite_with_rosbags(move['dir'], root / name, version, storage, compression)
        out[name] = root / name
    return out


@pytest.mark.parametrize('variant', sorted(VARIANTS))
def test_b_every_verb_reads_bags_rosbags_wrote(foreign, move, variant, tmp_path):
    from pr_robot_bringup.verb.bag import play as bag_play
    from pr_robot_bringup.verb.bag import plot as bag_plot

    path = foreign[variant]
    files = sorted(p.name for p in path.iterdir())
    if 'zstd_file' in variant:
        assert any(f.endswith('.mcap.zstd') for f in files), files
    b = bag_mod.open_bag(path)
    info = bag_info.bag_info(b)
    assert {t['name']: t['count'] for t in info['topics']} == move['counts']
    assert info['storage_identifier'] == ('sqlite3' if 'sqlite3' in variant else 'mcap')
    assert info['version'] == int(variant[1])
    assert info['metadata']['rosbag2']['custom_data'] == {'case': 'case1'}
    assert info['unknown_types'] == []
    text = bag_info.format_info(info)
    assert 'Topic: /planner/plans' in text and 'Service:           0' in text
    # QoS of either metadata version reaches the player as rmw strings
    chosen, notes = bag_play.select_topics(info, ['joint_states'], None, clock=True)
    assert [t['name'] for t in chosen] == ['/joint_states'] and notes == []
    qos = [t['offered_qos_profiles'] for t in info['topics']]
    if 'sqlite3' not in variant:
        assert all(q and q[0]['reliability'] == 'reliable' for q in qos)
    # export: every topic, as many rows as messages
    res = bag_export.export_csv(b, tmp_path / 'csv')
    assert res['rows'] == move['counts'] and res['skipped'] == {}
    with open(res['files']['/controller/status'], newline='') as f:
        rows = list(csv.DictReader(f))
    assert rows[-1]['stage_name'] == 'STAGE_DONE'
    # plot's arrays equal those of the original bag (same samples, same decoded values)
    arr = bag_plot.run_arrays(b)
    ref = bag_plot.run_arrays(move['dir'])
    assert np.array_equal(arr['x'], ref['x']) and np.array_equal(arr['t'], ref['t'])
    assert [e[1] for e in arr['events']] == [e[1] for e in ref['events']]
    assert arr['reference'] is not None
    # recover: a complete bag in, the same messages out, nothing overwritten
    out = tmp_path / 'recovered'
    rec = bag_recover.recover_bag(b, out)
    assert rec['complete'] and rec['messages'] == sum(move['counts'].values())
    assert bag_info.bag_info(out)['message_count'] == rec['messages']
    with pytest.raises(FileExistsError):
        bag_recover.recover_bag(b, out)


def test_b_message_compression_is_refused_in_one_line(move, tmp_path):
    path = tmp_path / 'msgcomp'
    _rewrite_with_rosbags(move['dir'], path, 8, StoragePlugin.SQLITE3, CompressionMode.MESSAGE)
    with pytest.raises(bag_mod.BagError, match='message-compressed') as exc:
        bag_mod.open_bag(path)
    assert '\n' not in str(exc.value)


# ---------------------------------------------------------------------------------------------
# (c) rosbag2's own test bags, every verb as a process
# ---------------------------------------------------------------------------------------------

FIXTURES_README = ROOT / 'tests' / 'fixtures' / 'rosbag2' / 'README.md'


def rosbag2_fixture_dir() -> Path | None:
    """Where rosbag2's test bags are: $PR_ROBOT_ROSBAG2_BAGS, else shared/ beside the checkout."""
    for cand in (os.environ.get('PR_ROBOT_ROSBAG2_BAGS'),
                 ROOT.parent / 'shared' / 'fixtures' / 'rosbag2',
                 ROOT / 'tests' / 'fixtures' / 'rosbag2'):
        if cand and (Path(cand) / 'topics_and_services.mcap').is_file():
            return Path(cand)
    return None


#: (bag as named on the command line, relative to the fixture dir; expected topics/counts)
ROSBAG2_BAGS = {
    'topics_and_services.mcap': {'/parameter_events': 7, '/add_two_ints/_service_event': 6},
    'only_services.mcap': {'/add_two_ints/_service_event': 12},
    'bag_with_topics_and_service_events': {'/test_topic1': 1,
                                           '/test_service1/_service_event': 4},
    'cdr_test/metadata.yaml': {'/test_topic': 3, '/array_topic': 4},
    'wbag': {'AAA': 804, 'HHH': 726},
}


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / 'pr-robot'), 'bag', *args], capture_output=True, text=True,
                          timeout=120)


@pytest.mark.e2e
@pytest.mark.parametrize('name', sorted(ROSBAG2_BAGS))
def test_c_rosbag2_test_bags_through_every_verb(name, tmp_path):
    root = rosbag2_fixture_dir()
    if root is None:
        pytest.skip(f'rosbag2 test bags not found (see {FIXTURES_README.relative_to(ROOT)})')
    path = root / name
    info = bag_info.bag_info(path)
    counts = {t['name']: t['count'] for t in info['topics']}
    assert {k: counts.get(k) for k in ROSBAG2_BAGS[name]} == ROSBAG2_BAGS[name]
    runs = {
        'info': _run('info', str(path)),
        'info -t': _run('info', str(path), '-t', '--sort', 'count'),
        'info --json': _run('info', str(path), '--json'),
        'export': _run('export', str(path), '--csv', str(tmp_path / 'csv')),
        'plot': _run('plot', str(path), '-o', str(tmp_path / 'x.png')),
        'recover': _run('recover', str(path), '-o', str(tmp_path / 'rec')),
    }
    for what, res in runs.items():
        assert 'Traceback' not in res.stderr, (what, res.stderr)
        assert res.returncode in (0, 1), (what, res.returncode, res.stderr)
        if res.returncode:
            assert len(res.stderr.strip().splitlines()) == 1, (what, res.stderr)
    assert runs['info'].returncode == 0 and runs['export'].returncode in (0, 1)
    assert runs['recover'].returncode == 0
    assert 'no decodable joint_states' in runs['plot'].stderr  # not a recorded move
    events = [t for t in info['topics'] if t['service_event']]
    assert len(info['services']) == len(events)
    if any(t['count'] for t in events):
        assert 'Service information: Service: ' in runs['info'].stdout
        assert 'service events ->' in runs['export'].stdout  # exported, not a stray error
    assert runs['export'].stderr == '' or runs['export'].returncode == 1
