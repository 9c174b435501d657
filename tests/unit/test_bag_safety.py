"""
Bags are never lost or silently wrong (issue 16.4): outputs never onto an input (by inode) nor
over an existing file unless ``--overwrite``; corrupt chunks, summaries and length fields are
one-line errors (skipped only by ``recover``); bag content imports no module that is not an
installed ROS interface package.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
import struct
import sys

from mcap_ros2._dynamic import serialize_dynamic
from pr_robot_bag.outputs import OutputError
from pr_robot_bringup.cli import main as cli_main
import pytest

from pr_robot_bag import definitions as bag_definitions
from pr_robot_bag import info as bag_info
from pr_robot_bag import metadata as bag_metadata
from pr_robot_bag import reader as bag_reader
from pr_robot_bag import recover as bag_recover
from pr_robot_bag import typesupport
from pr_robot_bag import writer as bag_writer

JS = 'sensor_msgs/msg/JointState'


def write_bag(path: Path, n: int = 400, **kwargs) -> Path:
    """A small bag: ``n`` joint_states, several chunks."""
    _, text = bag_definitions.message_definition(JS)
    enc = serialize_dynamic(JS, text)[JS]
    with bag_writer.BagWriter(path, chunk_size=kwargs.pop('chunk_size', 4096), **kwargs) as w:
        w.add_topic('/joint_states', JS, [bag_metadata.qos_profile()])
        for i in range(n):
            w.write('/joint_states', enc({
                'header': {'stamp': {'sec': 0, 'nanosec': i * 1000}, 'frame_id': 'b'},
                'name': ['prismatic_joint', 'revolute_joint'], 'position': [0.001 * i, 0.5],
                'velocity': [0.0, 0.0], 'effort': [0.0, 0.0]}), i * 1000)
    return w.bag_path


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def run(capsys, *argv: str) -> tuple[int, str]:
    code = cli_main(['bag', *argv])
    err = capsys.readouterr().err
    assert 'Traceback' not in err
    return code, err


# -- outputs -----------------------------------------------------------------------------------

@pytest.mark.parametrize('link', ['hard', 'sym'])
def test_recover_never_writes_onto_its_input(tmp_path, capsys, link):
    bag = write_bag(tmp_path / 'c.mcap')
    before = digest(bag)
    other = tmp_path / 'h.mcap'
    (os.link if link == 'hard' else os.symlink)(bag, other)
    for extra in ([], ['--overwrite']):
        code, err = run(capsys, 'recover', str(bag), '-o', str(other), *extra)
        assert code == 1 and len(err.strip().splitlines()) == 1, err
    assert 'same file' in err
    assert digest(bag) == before and bag.stat().st_size > 0   # the repro: 0 bytes
    with pytest.raises(OutputError):
        bag_recover.recover(bag, other, overwrite=True)


def test_recover_refuses_an_existing_output_unless_overwrite(tmp_path, capsys):
    bag = write_bag(tmp_path / 'c.mcap')
    out = tmp_path / 'r.mcap'
    out.write_bytes(b'precious')
    code, err = run(capsys, 'recover', str(bag), '-o', str(out))
    assert code == 1 and 'exists' in err and out.read_bytes() == b'precious'
    assert cli_main(['bag', 'recover', str(bag), '-o', str(out), '--overwrite']) == 0
    assert len(list(bag_reader.read_messages(out))) == 400
    assert not [p for p in tmp_path.iterdir() if '.tmp' in p.name]  # no temporary left
    # a bag directory: the same rules, the input directory never replaced
    d = write_bag(tmp_path / 'dirbag')
    code, err = run(capsys, 'recover', str(d), '-o', str(d), '--overwrite')
    assert code == 1 and 'input' in err
    assert cli_main(['bag', 'recover', str(d), '-o', str(tmp_path / 'd2')]) == 0
    code, err = run(capsys, 'recover', str(d), '-o', str(tmp_path / 'd2'))
    assert code == 1 and 'exists' in err
    assert cli_main(['bag', 'recover', str(d), '-o', str(tmp_path / 'd2'), '--overwrite']) == 0
    assert bag_info.bag_info(tmp_path / 'd2')['message_count'] == 400


def test_export_and_plot_never_write_onto_the_bag_or_an_existing_file(tmp_path, capsys):
    bag = write_bag(tmp_path / 'c.mcap')
    before = digest(bag)
    csv_dir = tmp_path / 'csv'
    csv_dir.mkdir()
    os.link(bag, csv_dir / 'joint_states.csv')   # the CSV name is a hard link to the bag
    for extra in ([], ['--overwrite']):
        code, err = run(capsys, 'export', str(bag), '--csv', str(csv_dir), *extra)
        assert code == 1 and len(err.strip().splitlines()) == 1, err
    assert digest(bag) == before
    (csv_dir / 'joint_states.csv').unlink()
    assert cli_main(['bag', 'export', str(bag), '--csv', str(csv_dir)]) == 0
    first = (csv_dir / 'joint_states.csv').read_text()
    code, err = run(capsys, 'export', str(bag), '--csv', str(csv_dir))
    assert code == 1 and 'exists' in err
    assert cli_main(['bag', 'export', str(bag), '--csv', str(csv_dir), '--overwrite']) == 0
    assert (csv_dir / 'joint_states.csv').read_text() == first
    fig = tmp_path / 'fig.png'
    os.symlink(bag, fig)
    for extra in ([], ['--overwrite']):
        code, err = run(capsys, 'plot', str(bag), '-o', str(fig), *extra)
        assert code == 1 and len(err.strip().splitlines()) == 1, err
    assert digest(bag) == before


# -- corruption --------------------------------------------------------------------------------

def _chunk_offsets(data: bytes) -> list[int]:
    out, pos = [], 8
    while pos + 9 <= len(data):
        op, length = struct.unpack_from('<BQ', data, pos)
        if op == 0x06:
            out.append(pos)
        if op == 0x02:
            break
        pos += 9 + length
    return out


@pytest.mark.parametrize('compression', ['zstd', 'lz4', ''])
def test_a_flipped_chunk_is_an_error_except_for_recover(tmp_path, capsys, compression):
    bag = write_bag(tmp_path / 'c.mcap', compression=compression)
    data = bytearray(bag.read_bytes())
    chunks = _chunk_offsets(bytes(data))
    assert len(chunks) > 4
    k = chunks[2] + 9 + 8 + 8 + 8 + 4 + 4 + len(compression) + 8 + 40   # inside chunk 2's data
    data[k] ^= 0x10
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(bytes(data))
    with pytest.raises(bag_reader.CorruptBag, match='CRC|decompress|corrupt'):
        list(bag_reader.read_messages(bad))
    with pytest.raises(bag_reader.CorruptBag):
        bag_info.bag_info(bad)
    for argv in (['info', str(bad)], ['export', str(bad), '--csv', str(tmp_path / 'x')],
                 ['plot', str(bad), '-o', str(tmp_path / 'x.png')]):
        code, err = run(capsys, *argv)
        assert code == 1 and len(err.strip().splitlines()) == 1 and 'corrupt' in err, err
    assert not (tmp_path / 'x.png').exists()
    res = bag_recover.recover(bad, tmp_path / 'r.mcap')   # the salvage skips and counts it
    assert res['bad_chunks'] == 1 and 0 < res['messages'] < 400
    info = bag_info.bag_info(tmp_path / 'r.mcap')   # and the recovered bag says so
    assert info['loss']['salvage'] == {'corrupt_chunks_skipped': '1'}
    assert 'bag recover dropped 1 corrupt chunks' in bag_info.format_info(info)


def test_damaged_lengths_and_summary_are_one_line_errors(tmp_path, capsys):
    bag = write_bag(tmp_path / 'c.mcap')
    data = bag.read_bytes()
    first = _chunk_offsets(data)[0]
    cases = {}
    huge = bytearray(data)   # chunk record length -> 2**62 (was a MemoryError)
    struct.pack_into('<Q', huge, first + 1, 1 << 62)
    cases['length'] = huge
    usize = bytearray(data)  # chunk's uncompressed size -> 2**40
    struct.pack_into('<Q', usize, first + 9 + 16, 1 << 40)
    cases['uncompressed_size'] = usize
    summ = bytearray(data)   # one bit in the summary section
    summary_start = struct.unpack_from('<Q', data, len(data) - 8 - 29 + 9)[0]
    summ[summary_start + 20] ^= 0x01
    cases['summary'] = summ
    for name, blob in cases.items():
        p = tmp_path / f'{name}.mcap'
        p.write_bytes(bytes(blob))
        with pytest.raises(bag_reader.CorruptBag):
            list(bag_reader.read_messages(p))
        code, err = run(capsys, 'info', str(p))
        assert code == 1 and len(err.strip().splitlines()) == 1, (name, err)


def test_a_cut_file_is_still_read_and_reported(tmp_path):
    bag = write_bag(tmp_path / 'c.mcap')
    data = bag.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) // 2])   # a crash: no footer, not corruption
    got = list(bag_reader.read_messages(cut))
    assert 0 < len(got) < 400
    assert bag_info.bag_info(cut)['complete'] is False


def test_the_writer_stores_a_data_section_crc_and_it_is_checked(tmp_path):
    bag = write_bag(tmp_path / 'c.mcap', compression='')
    data = bytearray(bag.read_bytes())
    summary_start = struct.unpack_from('<Q', data, len(data) - 8 - 29 + 9)[0]
    (crc,) = struct.unpack_from('<I', data, summary_start - 4)
    assert crc != 0
    k = data.index(b'prismatic_joint')   # in the first chunk's data
    data[k + 3] ^= 0x01
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(bytes(data))
    with pytest.raises(bag_reader.CorruptBag):
        list(bag_reader.read_messages(bad))


# -- imports driven by bag content -------------------------------------------------------------

def test_type_names_import_only_installed_interface_packages(tmp_path, monkeypatch):
    marker = tmp_path / 'imported'
    pkg = tmp_path / 'evil_pkg'
    (pkg / 'msg').mkdir(parents=True)
    (pkg / '__init__.py').write_text(f'open({str(marker)!r}, "w").close()\n')
    (pkg / 'msg' / '__init__.py').write_text('class X:\n    pass\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    for name in ('evil_pkg/msg/X', 'os/msg/system', 'pr_robot_bag.writer/msg/X',
                 'antigravity/msg/X'):
        with pytest.raises(ImportError, match='installed'):
            typesupport.message_class(name)
        assert typesupport.rclpy_decoder(name) is None
    assert not marker.exists() and 'evil_pkg' not in sys.modules
    assert 'antigravity' not in sys.modules
    assert bag_definitions.is_installed_interface(JS)
    assert typesupport.message_class(JS).__name__ == 'JointState'
    assert typesupport.message_class('pr_robot_msgs/msg/Plan').__name__ == 'Plan'


def test_files_written_atomically_get_the_mode_of_any_new_file(tmp_path):
    """The atomic writers (plots, CSVs, recovered bags) wrote 0600 files: mkstemp's mode, not
    the umask's (a fresh-clone trial, session 10: the plot and CSVs 0600, the bag 0644)."""
    from pr_robot_bag.outputs import atomic_file

    old = os.umask(0o027)
    try:
        with atomic_file(tmp_path / 'a.csv') as tmp:
            tmp.write_text('x\n')
    finally:
        os.umask(old)
    assert (tmp_path / 'a.csv').stat().st_mode & 0o777 == 0o640
    with atomic_file(tmp_path / 'b.csv') as tmp:
        tmp.write_text('y\n')
    assert (tmp_path / 'b.csv').stat().st_mode & 0o777 == 0o666 & ~old
