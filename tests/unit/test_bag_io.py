"""Unit tests of pr_robot_bag (writer, definitions, metadata, reader, info, recover, export) (no rclpy): definitions, writer, readers, recover.

Round trips go through independent code where it exists: messages are encoded with
mcap-ros2-support's dynamic encoder and read back with mcap's own reader + mcap-ros2-support's
decoder, as foxglove/mcap's python tests do with BytesIO.
"""

from __future__ import annotations

import io
import json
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
