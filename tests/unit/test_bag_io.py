"""Unit tests of pr_robot_bag (writer, definitions, metadata, reader, info, recover, export) (no rclpy): definitions, writer, readers, recover.

Round trips go through independent code where it exists: messages are encoded with
mcap-ros2-support's dynamic encoder and read back with mcap's own reader + mcap-ros2-support's
decoder, as foxglove/mcap's python tests do with BytesIO.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
import sys

from mcap.reader import make_reader
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory
import numpy as np
from pr_robot_bringup.verb.bag import play as bag_play
from pr_robot_bringup.verb.bag import plot as bag_plot
import pytest
import yaml

from pr_robot_bag import definitions as bag_definitions
from pr_robot_bag import export as bag_export
from pr_robot_bag import info as bag_info
from pr_robot_bag import metadata as bag_metadata
from pr_robot_bag import reader as bag_reader
from pr_robot_bag import recover as bag_recover
from pr_robot_bag import writer as bag_writer
from pr_robot_bringup import trace

DELIM = '=' * 80


def _fake_prefix(root: Path) -> Path:
    """An install prefix with a tiny interface tree (pkg a depends on pkg b and itself)."""
    a = root / 'share' / 'a' / 'msg'
    b = root / 'share' / 'b' / 'msg'
    a.mkdir(parents=True)
    b.mkdir(parents=True)
    (a / 'Outer.msg').write_text('# outer\nuint8 K=3\nb/Inner[] xs\nLocal l\nfloat64 v\n')
    (a / 'Local.msg').write_text('string name\n')
    (b / 'Inner.msg').write_text('a/Local[<=2] ls\nint32 i\n')
    (a / 'OnlyIdl.idl').write_text('module a { module msg { struct OnlyIdl { long x; }; }; };\n')
    (a / 'Outer.json').write_text(json.dumps(
        {'type_hashes': [{'type_name': 'a/msg/Outer', 'hash_string': 'RIHS01_' + 'ab' * 32},
                         {'type_name': 'b/msg/Inner', 'hash_string': 'RIHS01_' + 'cd' * 32}]}))
    return root


def test_definition_text_follows_rosbag2_rules(tmp_path):
    prefix = [str(_fake_prefix(tmp_path))]
    enc, text = bag_definitions.message_definition('a/msg/Outer', prefix)
    # root verbatim; deps sorted per level (a/Local < b/Inner), depth-first, each once; an
    # unqualified field type belongs to the same package; array suffixes are stripped.
    expected = ('# outer\nuint8 K=3\nb/Inner[] xs\nLocal l\nfloat64 v\n'
                f'\n{DELIM}\nMSG: a/Local\nstring name\n'
                f'\n{DELIM}\nMSG: b/Inner\na/Local[<=2] ls\nint32 i\n')
    assert enc == 'ros2msg'
    assert text == expected
    assert bag_definitions.message_definition('a/Outer', prefix) == (enc, text)


def test_definition_falls_back_to_idl_then_unknown(tmp_path):
    prefix = [str(_fake_prefix(tmp_path))]
    enc, text = bag_definitions.message_definition('a/msg/OnlyIdl', prefix)
    assert enc == 'ros2idl'
    assert text.startswith(f'{DELIM}\nIDL: a/msg/OnlyIdl\nmodule a')
    assert bag_definitions.message_definition('a/msg/Missing', prefix) == ('unknown', '')
    assert bag_definitions.message_definition('not a type', prefix) == ('unknown', '')


def test_type_hash_lookup(tmp_path):
    prefix = [str(_fake_prefix(tmp_path))]
    assert bag_definitions.topic_type_hash('a/msg/Outer', prefix) == 'RIHS01_' + 'ab' * 32
    assert bag_definitions.topic_type_hash('a/msg/Local', prefix) == ''


def test_search_order_ament_prefix_path_first(tmp_path, monkeypatch):
    first = tmp_path / 'first'
    second = _fake_prefix(tmp_path / 'second')
    (first / 'share' / 'a' / 'msg').mkdir(parents=True)
    (first / 'share' / 'a' / 'msg' / 'Local.msg').write_text('int64 overridden\n')
    monkeypatch.setenv('AMENT_PREFIX_PATH', f'{first}:{second}')
    assert bag_definitions.share_dirs()[:2] == [first / 'share', second / 'share']
    assert bag_definitions.share_dirs()[-1] == Path(sys.prefix) / 'share'
    assert bag_definitions.message_definition('a/msg/Local') == ('ros2msg', 'int64 overridden\n')


def _installed(type_name: str) -> bool:
    return bag_definitions.find_interface_file(type_name, '.msg') is not None


def test_real_jointstate_definition_is_parsable():
    assert _installed('sensor_msgs/msg/JointState'), 'set-up must install sensor_msgs'
    enc, text = bag_definitions.message_definition('sensor_msgs/msg/JointState')
    assert enc == 'ros2msg'
    assert text.index(f'{DELIM}\nMSG: std_msgs/Header\n') < text.index(
        f'{DELIM}\nMSG: builtin_interfaces/Time\n')
    assert text.count('MSG: ') == 2
    assert bag_definitions.topic_type_hash('sensor_msgs/msg/JointState').startswith('RIHS01_')
    serialize_dynamic('sensor_msgs/msg/JointState', text)  # mcap-ros2-support parses it


def _joint_state(i: int) -> dict:
    return {'header': {'stamp': {'sec': i // 1000, 'nanosec': (i % 1000) * 1_000_000},
                       'frame_id': 'base_link'},
            'name': ['prismatic_joint', 'revolute_joint'],
            'position': [0.001 * i, -0.5 + 1e-4 * i], 'velocity': [0.1, float(i)],
            'effort': [float('nan'), 0.0]}


def _encoders():
    _, js = bag_definitions.message_definition('sensor_msgs/msg/JointState')
    _, fa = bag_definitions.message_definition('std_msgs/msg/Float64MultiArray')
    return (serialize_dynamic('sensor_msgs/msg/JointState', js)['sensor_msgs/msg/JointState'],
            serialize_dynamic('std_msgs/msg/Float64MultiArray', fa)[
                'std_msgs/msg/Float64MultiArray'])


def _write_run(target, n: int = 500, **kwargs) -> list[tuple[str, int, bytes]]:
    enc_js, enc_fa = _encoders()
    qos = [bag_metadata.qos_profile(depth=0, history='unknown', reliability='reliable')]
    w = bag_writer.BagWriter(target, custom_data={'case': 'case1', 'seed': 7, 'p1': 1.0},
                          **kwargs)
    w.add_topic('/joint_states', 'sensor_msgs/msg/JointState', qos)
    w.add_topic('/effort_controller/commands', 'std_msgs/msg/Float64MultiArray', qos)
    written = []
    for i in range(n):
        t = 1_000_000 * i + 5
        data = enc_js(_joint_state(i))
        w.write('/joint_states', data, t, t - 3)
        written.append(('/joint_states', t, data))
        cmd = enc_fa({'layout': {'dim': [], 'data_offset': 0}, 'data': [0.25 * i]})
        w.write('/effort_controller/commands', cmd, t + 100)
        written.append(('/effort_controller/commands', t + 100, cmd))
    w.finish()
    w.finish()  # idempotent
    return written


def test_bytesio_round_trip_with_independent_reader():
    buf = io.BytesIO()
    written = _write_run(buf, n=300)
    buf.seek(0)
    reader = make_reader(buf, decoder_factories=[DecoderFactory()])
    assert reader.get_header().profile == 'ros2'
    summary = reader.get_summary()
    assert summary.statistics.message_count == 600
    assert summary.statistics.channel_count == 2 and summary.chunk_indexes
    chans = {c.topic: c for c in summary.channels.values()}
    assert set(chans) == {'/joint_states', '/effort_controller/commands'}
    for ch in chans.values():
        assert ch.message_encoding == 'cdr'
        assert ch.metadata['topic_type_hash'].startswith('RIHS01_')
        profiles = yaml.safe_load(ch.metadata['offered_qos_profiles'])
        assert set(profiles[0]) == {
            'history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions'}
        assert profiles[0]['deadline'] == {'sec': 0, 'nsec': 0}
        assert summary.schemas[ch.schema_id].encoding == 'ros2msg'
    decoded = list(reader.iter_decoded_messages(log_time_order=True))
    assert [(c.topic, m.log_time, m.data) for _, c, m, _ in decoded] == written
    for k, (_, ch, msg, obj) in enumerate(decoded[::2]):
        assert ch.topic == '/joint_states'
        assert list(obj.name) == ['prismatic_joint', 'revolute_joint']
        assert obj.position[0] == pytest.approx(0.001 * k) and obj.velocity[1] == k
        assert np.isnan(obj.effort[0])
        assert msg.publish_time == msg.log_time - 3
    for k, (_, ch, msg, obj) in enumerate(decoded[1::2]):
        assert list(obj.data) == [0.25 * k] and msg.publish_time == msg.log_time
    metas = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
    assert len(metas) == 2  # at open and at finish, as rosbag2 does
    final = yaml.safe_load(metas[-1].metadata['serialized_metadata'])
    assert final['version'] == 9 and final['storage_identifier'] == 'mcap'
    assert final['message_count'] == 600
    assert final['custom_data'] == {'case': 'case1', 'seed': '7', 'p1': '1.0'}
    assert final['duration']['nanoseconds'] == written[-1][1] - written[0][1]
    assert final['starting_time']['nanoseconds_since_epoch'] == written[0][1]
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in final['topics_with_message_count']}
    assert counts == {'/joint_states': 300, '/effort_controller/commands': 300}
    qos = final['topics_with_message_count'][0]['topic_metadata']['offered_qos_profiles']
    assert isinstance(qos, list) and qos[0]['reliability'] == 'reliable'  # v9: a sequence


def test_read_messages_is_log_time_ordered(tmp_path):
    path = tmp_path / 'ooo.mcap'
    _, enc_fa = _encoders()
    times = [50, 10, 30, 10, 20, 60, 0]
    with bag_writer.BagWriter(path, chunk_size=64) as w:  # tiny chunks: order across chunks
        w.add_topic('/a', 'std_msgs/msg/Float64MultiArray')
        for k, t in enumerate(times):
            w.write('/a', enc_fa({'layout': {'dim': [], 'data_offset': 0}, 'data': [k]}), t)
    got = list(bag_reader.read_messages(path))
    assert [m.log_time_ns for m in got] == sorted(times)
    assert [m.type for m in got] == ['std_msgs/msg/Float64MultiArray'] * len(times)
    # the scanning reader (used for unfinished files) gives the same order
    with open(path, 'rb') as f:
        scanned = bag_reader._scan_messages(f, None)
    assert [(m.log_time_ns, m.data) for m in scanned] == [(m.log_time_ns, m.data) for m in got]
    assert [m.topic for m in bag_reader.read_messages(path, topics=['/b'])] == []


def test_bag_info_indexed_and_scanned_agree(tmp_path):
    path = tmp_path / 'run.mcap'
    _write_run(path, n=1000)
    info = bag_info.bag_info(path)
    assert info['indexed'] and info['profile'] == 'ros2'
    assert info['message_count'] == 2000
    assert info['duration_s'] == pytest.approx((999e6 + 100) * 1e-9)
    topics = {t['name']: t for t in info['topics']}
    assert topics['/joint_states']['count'] == 1000
    assert topics['/joint_states']['rate_hz'] == pytest.approx(1000.0)
    assert topics['/joint_states']['type'] == 'sensor_msgs/msg/JointState'
    assert info['metadata']['rosbag2']['custom_data']['case'] == 'case1'
    assert info['unknown_types'] == []
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(path.read_bytes()[:-200])  # footer and summary tail gone
    scanned = bag_info.bag_info(cut)
    assert not scanned['indexed']
    assert scanned['message_count'] == 2000
    assert {t['name']: t['count'] for t in scanned['topics']} == {
        n: t['count'] for n, t in topics.items()}
    assert bag_info.format_info(info).count('Topic: ') == 2


def test_foreign_bag_and_unknown_types_are_reported(tmp_path):
    """A bag from another writer: no channel metadata, a schema-less and an IDL channel."""
    from mcap.writer import Writer

    path = tmp_path / 'foreign.mcap'
    _, js_text = bag_definitions.message_definition('sensor_msgs/msg/JointState')
    enc_js, _ = _encoders()
    with open(path, 'wb') as f:
        w = Writer(f)
        w.start(profile='ros2', library='someone else')
        sid = w.register_schema('sensor_msgs/msg/JointState', 'ros2msg', js_text.encode())
        c1 = w.register_channel('/js', 'cdr', sid)
        c2 = w.register_channel('/blob', 'cdr', 0)
        sid3 = w.register_schema('x_msgs/msg/Y', 'ros2idl', b'module x {};')
        c3 = w.register_channel('/idl', 'cdr', sid3)
        for i in range(5):
            w.add_message(c1, i, enc_js(_joint_state(i)), i)
            w.add_message(c2, i, b'\x00\x01\x00\x00', i)
            w.add_message(c3, i, b'\x00\x01\x00\x00', i)
        w.finish()
    info = bag_info.bag_info(path)
    assert info['message_count'] == 15 and info['metadata'] == {}
    dec = {t['name']: t['decodable'] for t in info['topics']}
    assert dec == {'/js': True, '/blob': False, '/idl': True}
    assert info['unknown_types'] == ['(no schema)']
    unknown: dict[str, str] = {}
    got = list(bag_reader.decode_messages(path, unknown=unknown))
    assert [m.topic for m in got] == ['/js'] * 5
    assert set(unknown) == {'/blob', '/idl'}
    res = bag_export.export_csv(path, tmp_path / 'csv')
    assert list(res['files']) == ['/js'] and set(res['skipped']) == {'/blob', '/idl'}
    header = (tmp_path / 'csv' / 'js.csv').read_text().splitlines()[0].split(',')
    assert header[:3] == ['log_time_ns', 'publish_time_ns', 'log_time_s']
    assert 'position[1]' in header and 'header.frame_id' in header


def test_export_csv_values(tmp_path):
    path = tmp_path / 'run.mcap'
    _write_run(path, n=20)
    res = bag_export.export_csv(path, tmp_path / 'csv')
    assert res['rows'] == {'/joint_states': 20, '/effort_controller/commands': 20}
    import csv

    with open(res['files']['/effort_controller/commands']) as f:
        rows = list(csv.DictReader(f))
    assert [float(r['data[0]']) for r in rows] == [0.25 * i for i in range(20)]
    assert rows[3]['log_time_s'] == bag_info.ns_to_s_text(3_000_105) == '0.003000105'
    with open(res['files']['/joint_states']) as f:
        rows = list(csv.DictReader(f))
    assert rows[7]['name[1]'] == 'revolute_joint' and rows[7]['effort[0]'] == 'nan'


def test_unfinished_file_loses_only_the_open_chunk(tmp_path):
    """What a SIGKILL leaves: the file as written so far, without summary or footer."""
    path = tmp_path / 'killed.mcap'
    enc_js, _ = _encoders()
    clock = [0.0]
    w = bag_writer.BagWriter(path, chunk_size=8 * 1024, flush_period_s=1.0,
                          monotonic=lambda: clock[0])
    w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    sent = []
    for i in range(2000):
        data = enc_js(_joint_state(i))
        w.write('/joint_states', data, i * 1_000_000)
        sent.append(data)
    # the writer is never finished: read what is on disk now
    snapshot = tmp_path / 'snapshot.mcap'
    snapshot.write_bytes(path.read_bytes())
    with pytest.raises(Exception):
        make_reader(open(snapshot, 'rb')).get_summary()
    out = tmp_path / 'recovered.mcap'
    res = bag_recover.recover(snapshot, out)
    got = [m.data for m in bag_reader.read_messages(out)]
    per_chunk = 8 * 1024 // len(sent[0]) + 1
    assert got == sent[:len(got)]  # a prefix, byte for byte, in order
    assert 0 < len(sent) - len(got) <= per_chunk
    assert res['messages'] == len(got) and not res['complete']
    info = bag_info.bag_info(out)
    assert info['indexed'] and info['message_count'] == len(got)
    rb = info['metadata']['rosbag2']
    assert rb['message_count'] == len(got)  # the rewritten rosbag2 record has true counts
    # time-based flush: after flush_period_s the open chunk is on disk too
    clock[0] = 1.5
    w.write('/joint_states', sent[0], 2000 * 1_000_000)
    snapshot.write_bytes(path.read_bytes())
    with pytest.raises(FileExistsError):  # a bag is never overwritten
        bag_recover.recover(snapshot, out)
    out.unlink()
    res = bag_recover.recover(snapshot, out)
    assert res['messages'] == 2001
    w.finish()


def test_recover_every_cut_point_keeps_a_prefix(tmp_path):
    path = tmp_path / 'run.mcap'
    written = _write_run(path, n=200, chunk_size=2048)
    data = path.read_bytes()
    out = tmp_path / 'r.mcap'
    last = -1
    for cut in range(8, len(data) + 1, max(1, len(data) // 60)):
        src = tmp_path / 'cut.mcap'
        src.write_bytes(data[:cut])
        out.unlink(missing_ok=True)
        res = bag_recover.recover(src, out)
        got = [(m.topic, m.log_time_ns, m.data) for m in bag_reader.read_messages(out)]
        assert got == written[:len(got)]
        assert len(got) >= last  # longer files never recover fewer messages
        last = len(got)
    out.unlink()
    res = bag_recover.recover(path, out)
    assert res['complete'] and res['messages'] == len(written)
    with pytest.raises(ValueError):
        bag_recover.recover(path, path)


def test_recover_skips_a_corrupt_chunk(tmp_path):
    path = tmp_path / 'run.mcap'
    written = _write_run(path, n=300, chunk_size=2048, compression='')
    data = bytearray(path.read_bytes())
    k = data.index(b'prismatic_joint', len(data) // 3)  # inside some middle chunk
    data[k] ^= 0xFF
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(bytes(data))
    res = bag_recover.recover(bad, tmp_path / 'r.mcap')
    assert res['bad_chunks'] == 1
    got = [(m.topic, m.log_time_ns, m.data) for m in bag_reader.read_messages(tmp_path / 'r.mcap')]
    assert 0 < len(written) - len(got) < len(written) // 4
    assert set(got) <= set(written)


def test_qos_profile_infinite_and_yaml():
    p = bag_metadata.qos_profile(history='keep_last', depth=10,
                            deadline_ns=bag_metadata.DURATION_INFINITE_NS, lifespan_ns=1_500_000_000)
    assert p['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
    assert p['lifespan'] == {'sec': 1, 'nsec': 500_000_000}
    assert yaml.safe_load(bag_metadata.qos_profiles_yaml([p])) == [p]
    assert bag_metadata.qos_profiles_yaml([]) == ''


def test_play_schedule():
    idx, off = bag_play.play_schedule([0, 1_000_000_000, 2_000_000_000, 3_000_000_000], 2.0,
                                     start_offset_s=0.5)
    assert idx == [1, 2, 3] and off == pytest.approx([0.0, 0.5, 1.0])
    assert bag_play.play_schedule([], 1.0) == ([], [])
    with pytest.raises(ValueError):
        bag_play.play_schedule([0], 0.0)


def test_stage_labels():
    assert bag_plot._stage_label('STAGE_2', 3) == 'stage 2'
    assert bag_plot._stage_label('STAGE_AWAIT_PLAN', 2) == 'await plan'
    assert trace.joint_order(['revolute_joint', 'prismatic_joint']) == (1, 0)


@pytest.mark.parametrize('compression', ['zstd', 'lz4', ''])
def test_fast_chunk_reader_equals_mcap_reader(tmp_path, compression):
    path = tmp_path / 'run.mcap'
    _write_run(path, n=700, chunk_size=4096, compression=compression)
    with open(path, 'rb') as f:
        ref = [(c.topic, s.name, m.log_time, m.publish_time, m.data)
               for s, c, m in make_reader(f).iter_messages(log_time_order=True)]
    assert [tuple(m) for m in bag_reader.read_messages(path)] == ref
    only = [tuple(m) for m in bag_reader.read_messages(path, ['/effort_controller/commands'])]
    assert only == [r for r in ref if r[0] == '/effort_controller/commands']


# ---------------------------------------------------------------------------------------------
# Bag directories, metadata versions, inputs (issue 14 items 2-3)
# ---------------------------------------------------------------------------------------------

from pr_robot_bag import bag as bag_mod  # noqa: E402

# rosbag2's own metadata.yaml (rosbag2_tests/resources/mcap/bag_with_topics_and_service_events,
# one topic kept): version 8, QoS as a YAML string with rmw's integer policies.
ROSBAG2_V8_TOPIC = {
    'name': '/test_topic1', 'type': 'test_msgs/msg/Strings', 'serialization_format': 'cdr',
    'offered_qos_profiles': '- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n'
                            '  deadline:\n    sec: 9223372036\n    nsec: 854775807\n'
                            '  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n'
                            '  liveliness: 1\n  liveliness_lease_duration:\n'
                            '    sec: 9223372036\n    nsec: 854775807\n'
                            '  avoid_ros_namespace_conventions: false'}


def test_qos_of_metadata_v8_and_v9_read_alike():
    v8 = bag_metadata.parse_qos_profiles(ROSBAG2_V8_TOPIC['offered_qos_profiles'])
    assert v8 == [bag_metadata.qos_profile(
        history='unknown', depth=0, reliability='reliable', durability='volatile',
        deadline_ns=bag_metadata.DURATION_INFINITE_NS,
        lifespan_ns=bag_metadata.DURATION_INFINITE_NS,  # Foxy's Fast DDS infinity
        liveliness='automatic',
        liveliness_lease_duration_ns=bag_metadata.DURATION_INFINITE_NS)]
    v9 = bag_metadata.parse_qos_profiles(bag_metadata.qos_profiles_yaml(v8))
    assert v9 == v8 == bag_metadata.parse_qos_profiles(v8)
    assert bag_metadata.parse_qos_profiles('') == []
    assert bag_metadata.parse_qos_profiles('{not: [yaml') == []
    assert bag_metadata.parse_qos_profiles(['junk', {'reliability': 2}])[0]['reliability'] \
        == 'best_effort'


def test_bag_directory_as_rosbag2_writes_it(tmp_path):
    path = tmp_path / 'runs' / 'case1'
    _write_run(path, n=30)
    assert sorted(p.name for p in path.iterdir()) == ['case1_0.mcap', 'metadata.yaml']
    text = (path / 'metadata.yaml').read_text()
    lines = text.splitlines()
    # yaml-cpp's block layout, as in rosbag2's own metadata.yaml files
    assert lines[:3] == ['rosbag2_bagfile_information:', '  version: 9',
                         '  storage_identifier: mcap']
    assert '  topics_with_message_count:' in lines
    assert '    - topic_metadata:' in lines and '        offered_qos_profiles:' in lines
    assert '          - history: unknown' in lines
    assert '  compression_format: ""' in lines and '  relative_file_paths:' in lines
    assert '    - case1_0.mcap' in lines and '    - path: case1_0.mcap' in lines
    assert '    seed: "7"' in lines  # a number-like string stays a string
    meta = yaml.safe_load(text)['rosbag2_bagfile_information']
    assert list(meta) == ['version', 'storage_identifier', 'duration', 'starting_time',
                          'message_count', 'topics_with_message_count', 'compression_format',
                          'compression_mode', 'relative_file_paths', 'files', 'custom_data',
                          'ros_distro']
    assert meta['message_count'] == 60 and meta['files'][0]['message_count'] == 60
    assert meta['custom_data'] == {'case': 'case1', 'seed': '7', 'p1': '1.0'}
    # the MCAP file's own rosbag2 record says the same
    with open(path / 'case1_0.mcap', 'rb') as f:
        rec = [m for m in make_reader(f).iter_metadata() if m.name == 'rosbag2'][-1]
    assert yaml.safe_load(rec.metadata['serialized_metadata']) == meta
    # every way of naming it reads the same bag
    for name in (path, path / 'metadata.yaml', path / 'case1_0.mcap'):
        assert bag_info.bag_info(name)['message_count'] == 60
    with pytest.raises(FileExistsError):
        bag_writer.BagWriter(path)
    with pytest.raises(FileExistsError):
        bag_writer.BagWriter(path / 'case1_0.mcap')
    assert len(list(bag_reader.read_messages(path))) == 60  # nothing was overwritten


def test_split_bag_files_in_order_and_crashed_directory(tmp_path):
    """A directory without metadata.yaml (crash) is read by split index; files as given too."""
    d = tmp_path / 'split'
    d.mkdir()
    _, enc_fa = _encoders()
    for k in (0, 1, 10, 2):
        with bag_writer.BagWriter(d / f'split_{k}.mcap') as w:
            w.add_topic('/a', 'std_msgs/msg/Float64MultiArray')
            w.write('/a', enc_fa({'layout': {'dim': [], 'data_offset': 0}, 'data': [k]}),
                    1000 + k)
    b = bag_mod.open_bag(d)
    assert [f.name for f in b.files] == ['split_0.mcap', 'split_1.mcap', 'split_2.mcap',
                                         'split_10.mcap']
    info = bag_info.bag_info(d)
    assert info['message_count'] == 4 and info['topics'][0]['count'] == 4
    assert [m.log_time_ns for m in bag_reader.read_messages(d)] == [1000, 1001, 1002, 1010]
    two = [str(d / 'split_2.mcap'), str(d / 'split_0.mcap')]
    assert [f.name for f in bag_mod.open_bag(two).files] == ['split_2.mcap', 'split_0.mcap']
    assert bag_info.bag_info(two)['message_count'] == 2
    out = bag_recover.recover_bag(d, tmp_path / 'fixed')
    assert out['messages'] == 4
    meta = yaml.safe_load((tmp_path / 'fixed' / 'metadata.yaml').read_text())
    assert meta['rosbag2_bagfile_information']['relative_file_paths'] == [
        'split_0.mcap', 'split_1.mcap', 'split_2.mcap', 'split_10.mcap']


def test_file_compressed_and_sqlite3_bags(tmp_path):
    import sqlite3

    import zstandard

    src = tmp_path / 'run.mcap'
    written = _write_run(src, n=10)
    # file compression as rosbag2 writes it: <name>_0.mcap.zstd listed in metadata.yaml
    d = tmp_path / 'zbag'
    d.mkdir()
    (d / 'zbag_0.mcap.zstd').write_bytes(zstandard.compress(src.read_bytes()))
    meta = bag_metadata.bag_metadata([], 'zbag_0.mcap.zstd', 0, 0)
    meta.update(compression_format='zstd', compression_mode='FILE')
    (d / 'metadata.yaml').write_text(bag_metadata.metadata_yaml(meta))
    got = [(m.topic, m.log_time_ns, m.data) for m in bag_reader.read_messages(d)]
    assert got == written
    assert bag_info.bag_info(d / 'zbag_0.mcap.zstd')['message_count'] == 20
    # sqlite3, rosbag2's schema (version 9 tables)
    s = tmp_path / 'sq'
    s.mkdir()
    db = sqlite3.connect(s / 'sq_0.db3')
    db.executescript(
        'CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT, type TEXT, '
        'serialization_format TEXT, offered_qos_profiles TEXT, type_description_hash TEXT);'
        'CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER, timestamp INTEGER, '
        'data BLOB);')
    db.execute("INSERT INTO topics VALUES (7, '/effort_controller/commands', "
               "'std_msgs/msg/Float64MultiArray', 'cdr', ?, '')",
               (ROSBAG2_V8_TOPIC['offered_qos_profiles'],))
    cmds = [w for w in written if w[0] == '/effort_controller/commands']
    db.executemany('INSERT INTO messages(topic_id, timestamp, data) VALUES (7, ?, ?)',
                   [(t, d_) for _, t, d_ in cmds])
    db.commit()
    db.close()
    meta = bag_metadata.bag_metadata([], 'sq_0.db3', 0, 0)
    meta['storage_identifier'] = 'sqlite3'
    (s / 'metadata.yaml').write_text(bag_metadata.metadata_yaml(meta))
    info = bag_info.bag_info(s)
    assert info['storage_identifier'] == 'sqlite3' and info['message_count'] == 10
    assert info['topics'][0]['offered_qos_profiles'][0]['durability'] == 'volatile'
    res = bag_export.export_csv(s, tmp_path / 'csv')
    assert res['rows'] == {'/effort_controller/commands': 10}


@pytest.mark.parametrize('make, words', [
    (lambda p: None, 'no such file or directory'),
    (lambda p: p.write_bytes(b'junk'), 'not a bag'),
    (lambda p: p.mkdir(), 'no bag files'),
    (lambda p: (p.mkdir(), (p / 'metadata.yaml').write_text(
        'rosbag2_bagfile_information:\n  relative_file_paths: [x_0.mcap]\n')),
     'x_0.mcap is listed in metadata.yaml but missing'),
    (lambda p: (p.mkdir(), (p / 'metadata.yaml').write_text(': : :\n')), 'cannot read'),
    (lambda p: (p.mkdir(), (p / 'metadata.yaml').write_text(
        'rosbag2_bagfile_information:\n  compression_mode: MESSAGE\n  compression_format: zstd\n'
        '  relative_file_paths: []\n')), 'message-compressed'),
    (lambda p: p.write_bytes(b'SQLite format 3\x00' + bytes(100)), 'with its bag directory'),
    (lambda p: p.write_bytes(b'\x28\xb5\x2f\xfd' + bytes(10)), 'not named *.mcap.zstd'),
])
def test_bad_inputs_are_one_line_bag_errors(tmp_path, make, words):
    p = tmp_path / 'x'
    make(p)
    with pytest.raises(bag_mod.BagError) as exc:
        bag_mod.open_bag(p)
    assert words in str(exc.value) and '\n' not in str(exc.value)


def test_service_event_definition_decodes_rosbag2_events():
    """A service event as rosbag2 records it: the .srv text as the schema."""
    name, text = bag_definitions.service_event_definition(
        'example_interfaces/srv/AddTwoInts_Event', 'int64 a\nint64 b\n---\nint64 sum\n')
    assert name == 'example_interfaces/msg/AddTwoIntsEvent'
    enc = serialize_dynamic(name, text)[name]
    data = enc({'info': {'event_type': 1, 'stamp': {'sec': 3, 'nanosec': 4},
                         'client_gid': list(range(16)), 'sequence_number': 9},
                'request': [{'a': 1, 'b': 2}], 'response': []})
    dec = DecoderFactory().decoder_for('cdr', type('S', (), {
        'name': name, 'encoding': 'ros2msg', 'data': text.encode(), 'id': 1})())
    msg = dec(data)
    assert msg.info.sequence_number == 9 and list(msg.info.client_gid) == list(range(16))
    assert msg.request[0].b == 2 and list(msg.response) == []
    assert bag_definitions.is_service_event('/add/_service_event',
                                            'example_interfaces/srv/AddTwoInts_Event')
    assert not bag_definitions.is_service_event('/add/_service_event', 'std_msgs/msg/String')
    assert bag_definitions.service_name('/add/_service_event') == '/add'


def test_info_text_sort_topic_names_and_custom_data(tmp_path):
    path = tmp_path / 'run'
    _write_run(path, n=30)
    info = bag_info.bag_info(path, sizes=True)
    assert bag_info.topic_names(info) == ['/effort_controller/commands', '/joint_states']
    assert bag_info.topic_names(info, 'type')[0] == '/joint_states'  # sensor_msgs < std_msgs
    text = bag_info.format_info(info)
    lines = text.splitlines()
    assert lines[0] == 'Files:             run_0.mcap'
    assert [ln.split(':')[0] for ln in lines[1:8]] == [
        'Bag size', 'Storage id', 'ROS Distro', 'Duration', 'Start', 'End', 'Messages']
    assert 'Service:           0' in lines
    custom = [ln for ln in lines if ln.startswith('Custom data:')]
    assert custom == ['Custom data:       3 keys (case=case1, seed=7) (--verbose lists them)']
    verbose = bag_info.format_info(info, verbose=True)
    assert '  p1: 1.0' in verbose and 'Size Contribution: ' in verbose
    with pytest.raises(ValueError):
        bag_info.format_info(info, sort='size')


def test_play_duration_and_negative_numbers():
    idx, off = bag_play.play_schedule([0, 10**9, 2 * 10**9, 3 * 10**9], 1.0, 1.0, 1.0)
    assert idx == [1, 2] and off == pytest.approx([0.0, 1.0])
    assert bag_play.play_schedule([0, 1], 1.0, 0.0, -1.0)[0] == [0, 1]
    assert bag_play.play_schedule([0, 1], 1.0, 0.0, float('inf'))[0] == [0, 1]
    with pytest.raises(ValueError):
        bag_play.play_schedule([0], 1.0, -1.0)
    from pr_robot_bringup.cli import build_parser

    args = build_parser().parse_args(['bag', 'play', 'b', '--rate', '-1e3',
                                      '--playback-duration', '-inf', '--start-offset', '-.5'])
    assert args.rate == -1000.0 and args.playback_duration == -math.inf
    assert args.start_offset == -0.5
    assert bag_play.parse_remaps(['/a:=/b']) == ['-r', '/a:=/b']
    with pytest.raises(ValueError):
        bag_play.parse_remaps(['/a=/b'])
