"""Raw DDS writers for the hardening tests: arbitrary bytes on any DDS topic (issue 16).

rclpy names every topic ``rt/<name>`` on the wire, so it cannot publish on a service's request
topic ``rq/<service>Request`` (nor the action's ``rq/<action>/_action/...Request``), where
malformed CDR would reach the service's own reader. ``tests/raw_writer.cpp`` does, with Fast
DDS directly: a participant with the QoS of a given rclpy node (this run's domain,
localhost-only discovery), a reliable keep-all writer of the given DDS type name whose samples
are the bytes given, encapsulation header included (what a raw rclpy publisher sends).

The library is compiled on first use with the system C++ compiler against the headers and
libraries of the ROS wheels in this interpreter's venv (~10-20 s once) and cached under the
temporary directory by source hash; the build command fails loudly (no skip).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time
from typing import Any

SOURCE = Path(__file__).resolve().parent / 'raw_writer.cpp'
LIBS = ('fastrtps', 'fastcdr', 'rcl', 'rmw_fastrtps_cpp')


def build() -> Path:
    """Compile (once per source and venv) and return the shared library's path."""
    prefix = Path(sys.prefix)
    source = SOURCE.read_bytes()
    key = hashlib.sha256(source + str(prefix).encode()).hexdigest()[:16]
    out_dir = Path(tempfile.gettempdir()) / f'pr_robot_rawdds_{os.getuid()}'
    lib = out_dir / f'raw_writer_{key}.so'
    if lib.exists():
        return lib
    compiler = shutil.which('g++') or shutil.which('c++')
    assert compiler, 'tests/rawdds.py needs a C++ compiler (g++) to build tests/raw_writer.cpp'
    include = prefix / 'include'
    incs = [f'-I{include}'] + [f'-I{d}' for d in sorted(include.iterdir()) if d.is_dir()]
    out_dir.mkdir(parents=True, exist_ok=True)
    tmp = out_dir / f'.raw_writer_{key}.{os.getpid()}.so'
    cmd = [compiler, '-std=c++17', '-O1', '-shared', '-fPIC', '-o', str(tmp), str(SOURCE),
           *incs, f'-L{prefix / "lib"}', *(f'-l{name}' for name in LIBS),
           f'-Wl,-rpath,{prefix / "lib"}']
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f'building {SOURCE.name} failed:\n{done.stderr[-3000:]}'
    os.replace(tmp, lib)   # atomic: parallel runs never load a half-written file
    return lib


_LIB: Any = None


def _lib() -> Any:
    global _LIB
    if _LIB is None:
        lib = ctypes.CDLL(str(build()))
        lib.raw_writer_create.restype = ctypes.c_void_p
        lib.raw_writer_create.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_char_p]
        lib.raw_writer_matched.argtypes = [ctypes.c_void_p]
        lib.raw_writer_write.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_uint32]
        lib.raw_writer_wait_acked.argtypes = [ctypes.c_void_p, ctypes.c_int]
        lib.raw_writer_destroy.argtypes = [ctypes.c_void_p]
        _LIB = lib
    return _LIB


class RawWriter:
    """Bytes on the DDS topic ``topic`` (taken literally) of DDS type ``type_name``, from a
    participant like the one of the rclpy ``node``."""

    def __init__(self, node: Any, topic: str, type_name: str):
        lib = _lib()
        with node.handle:
            pointer = node.handle.pointer
        self._handle = lib.raw_writer_create(pointer, topic.encode(), type_name.encode())
        assert self._handle, f'no raw DDS writer for {topic} ({type_name})'
        self.topic = topic

    def matched(self) -> int:
        """Readers of the topic matched with this writer."""
        return _lib().raw_writer_matched(self._handle)

    def wait_matched(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while self.matched() < 1:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.02)
        return True

    def write(self, payload: bytes) -> bool:
        return bool(_lib().raw_writer_write(self._handle, payload, len(payload)))

    def wait_acked(self, timeout_s: float) -> bool:
        """Every sample written was acknowledged by the matched readers (received)."""
        return bool(_lib().raw_writer_wait_acked(self._handle, int(timeout_s * 1000)))

    def close(self) -> None:
        if self._handle:
            _lib().raw_writer_destroy(self._handle)
            self._handle = None
