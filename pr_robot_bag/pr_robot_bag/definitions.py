"""
Message definitions (``ros2msg`` schema text) and RIHS01 type hashes from the installed
interface files, as rosbag2 finds them; no ROS import.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import re
import sys
from typing import Iterable

DEFINITION_DELIMITER = '=' * 80
# rosbag2's list (local_message_definition_source.cpp): these are never looked up as files.
PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string'})
# Field type at the start of a line, array suffix stripped (rosbag2's MSG_FIELD_TYPE_REGEX).
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_IDL_INCLUDE = re.compile(r'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)')
_ROS_NAME = r'[a-zA-Z][a-zA-Z0-9_]*'
_TYPE_2 = re.compile(rf'^({_ROS_NAME})/({_ROS_NAME})$')
_TYPE_3 = re.compile(rf'^({_ROS_NAME})/({_ROS_NAME})/({_ROS_NAME})$')

# ----------------------------------------------------------------------------------------------
# Interface files: definitions and type hashes
# ----------------------------------------------------------------------------------------------


def share_dirs(search_prefixes: Iterable[str] | None = None) -> list[Path]:
    """
    Return the ``share`` directories searched for interface files, in order.

    Each ``AMENT_PREFIX_PATH`` entry first (as ``ament_index`` does), then ``sys.prefix`` (the
    venv the ROS wheels and the suite's interfaces are installed into).
    """
    if search_prefixes is None:
        prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
        prefixes.append(sys.prefix)
    else:
        prefixes = list(search_prefixes)
    out: list[Path] = []
    for prefix in prefixes:
        share = Path(prefix) / 'share'
        if share not in out:
            out.append(share)
    return out


def split_type(type_name: str) -> tuple[str, str, str]:
    """
    Split ``pkg/msg/Type`` or ``pkg/Type`` into ``(pkg, 'msg', 'Type')``.

    Raises ``ValueError`` for a name rosbag2 would not understand either.
    """
    m = _TYPE_3.match(type_name)
    if m:
        return m.group(1), m.group(2), m.group(3)
    m = _TYPE_2.match(type_name)
    if m:
        return m.group(1), 'msg', m.group(2)
    raise ValueError(f'not a ROS interface type name: {type_name!r}')


def installed_interfaces(pkg: str, search_prefixes: Iterable[str] | None = None
                         ) -> frozenset[str]:
    """
    The interfaces (``msg/Type``, ``srv/Type``, ``action/Type``) the ament index lists for
    ``pkg`` (``share/ament_index/resource_index/rosidl_interfaces/<pkg>``, written by
    rosidl for every generated interface package), in every searched prefix; empty if none.
    """
    if not re.fullmatch(_ROS_NAME, pkg):
        return frozenset()
    out: set[str] = set()
    for share in share_dirs(search_prefixes):
        index = share / 'ament_index' / 'resource_index' / 'rosidl_interfaces' / pkg
        try:
            text = index.read_text(encoding='utf-8')
        except (OSError, UnicodeDecodeError):
            continue
        for line in text.splitlines():
            name, _, ext = line.strip().rpartition('.')
            if name and ext in ('msg', 'srv', 'action', 'idl'):
                out.add(name)
    return frozenset(out)


def is_installed_interface(type_name: str, search_prefixes: Iterable[str] | None = None
                           ) -> bool:
    """True if ``pkg/ns/Type`` is an interface of an installed ROS interface package."""
    try:
        pkg, ns, name = split_type(type_name)
    except ValueError:
        return False
    return f'{ns}/{name}' in installed_interfaces(pkg, search_prefixes)


def find_interface_file(type_name: str, ext: str,
                        search_prefixes: Iterable[str] | None = None) -> Path | None:
    """Return ``share/<pkg>/<ns>/<Type><ext>`` from the first prefix that has it, or None."""
    pkg, ns, name = split_type(type_name)
    for share in share_dirs(search_prefixes):
        cand = share / pkg / ns / f'{name}{ext}'
        if cand.is_file():
            return cand
    return None


def _msg_dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for m in _MSG_FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in PRIMITIVE_TYPES:
            continue
        deps.add(t if '/' in t else f'{package}/{t}')
    return sorted(deps)


def _idl_dependencies(text: str) -> list[str]:
    return sorted({m.group(1) for m in _IDL_INCLUDE.finditer(text)})


class DefinitionNotFound(LookupError):
    """An interface file needed for a definition is not installed."""


def message_definition(type_name: str,
                       search_prefixes: Iterable[str] | None = None) -> tuple[str, str]:
    """
    Return ``(encoding, text)`` of the schema rosbag2 writes for ``type_name``.

    ``ros2msg``: the root ``.msg`` text, then depth-first every dependency not yet written
    (sorted per level) as ``'\\n' + '=' * 80 + '\\nMSG: ' + dep + '\\n' + dep_text``, ``dep``
    being the field type as written (``std_msgs/Header``). If some ``.msg`` is missing, the
    ``.idl`` files are used the same way (``ros2idl``, every block with an ``IDL:`` delimiter);
    if neither works, ``('unknown', '')`` (rosbag2 does the same).
    """
    for fmt, ext, label in (('ros2msg', '.msg', 'MSG'), ('ros2idl', '.idl', 'IDL')):
        seen: set[str] = set()
        cache: dict[str, str] = {}

        def load(name: str, ext: str = ext) -> str:
            if name not in cache:
                path = find_interface_file(name, ext, search_prefixes)
                if path is None:
                    raise DefinitionNotFound(name)
                cache[name] = path.read_text(encoding='utf-8')
            return cache[name]

        def append(name: str, depth: int, fmt: str = fmt, label: str = label) -> str:
            if depth <= 0:
                raise RecursionError(f'definition of {type_name} nests too deep')
            text = load(name)
            pkg = split_type(name)[0]
            deps = _msg_dependencies(text, pkg) if fmt == 'ros2msg' else _idl_dependencies(text)
            out = text
            for dep in deps:
                if dep not in seen:
                    seen.add(dep)
                    out += f'\n{DEFINITION_DELIMITER}\n{label}: {dep}\n' + append(dep, depth - 1)
            return out

        try:
            text = append(type_name, 50)
        except DefinitionNotFound:
            continue
        except ValueError:
            return 'unknown', ''
        if fmt == 'ros2idl':
            text = f'{DEFINITION_DELIMITER}\nIDL: {type_name}\n' + text
        return fmt, text
    return 'unknown', ''


def topic_type_hash(type_name: str, search_prefixes: Iterable[str] | None = None) -> str:
    """
    Return the ``RIHS01_<sha256 hex>`` hash of ``type_name`` or ``''`` if it is not installed.

    Read from ``share/<pkg>/msg/<Type>.json`` (``type_hashes[0].hash_string``), the file rosidl
    generates; it equals what DDS endpoint info reports.
    """
    try:
        path = find_interface_file(type_name, '.json', search_prefixes)
    except ValueError:
        return ''
    if path is None:
        return ''
    try:
        doc = json.loads(path.read_text(encoding='utf-8'))
        full = '/'.join(split_type(type_name))
        for entry in doc.get('type_hashes', []):
            if entry.get('type_name') == full:
                return str(entry['hash_string'])
        return str(doc['type_hashes'][0]['hash_string'])
    except (OSError, ValueError, KeyError, IndexError):
        return ''




# ----------------------------------------------------------------------------------------------
# Service events (what ``ros2 bag record --all-services`` writes)
# ----------------------------------------------------------------------------------------------

#: rcl's RCL_SERVICE_INTROSPECTION_TOPIC_POSTFIX.
SERVICE_EVENT_POSTFIX = '/_service_event'
#: service_msgs/msg/ServiceEventInfo (Jazzy), used when the installed file is missing.
_SERVICE_EVENT_INFO = ('uint8 REQUEST_SENT = 0\nuint8 REQUEST_RECEIVED = 1\n'
                       'uint8 RESPONSE_SENT = 2\nuint8 RESPONSE_RECEIVED = 3\n'
                       'uint8 event_type\nbuiltin_interfaces/Time stamp\n'
                       'char[16] client_gid\nint64 sequence_number\n')


def is_service_event(topic: str, type_name: str) -> bool:
    """rosbag2's ``is_service_event_topic``: ``.../_service_event`` of a ``pkg/srv/X_Event``."""
    return (len(topic) > len(SERVICE_EVENT_POSTFIX) and topic.endswith(SERVICE_EVENT_POSTFIX)
            and '/srv/' in type_name and len(type_name) > len('_Event')
            and type_name.endswith('_Event'))


def service_name(topic: str) -> str:
    """``/add_two_ints/_service_event`` -> ``/add_two_ints``."""
    return topic[:-len(SERVICE_EVENT_POSTFIX)] if topic.endswith(SERVICE_EVENT_POSTFIX) else topic


def service_type(type_name: str) -> str:
    """``pkg/srv/X_Event`` -> ``pkg/srv/X``."""
    return type_name[:-len('_Event')] if type_name.endswith('_Event') else type_name


def service_event_definition(type_name: str, srv_text: str,
                             search_prefixes: Iterable[str] | None = None) -> tuple[str, str]:
    """
    Return ``(name, ros2msg text)`` that decodes a service event recorded with ``srv_text``.

    rosbag2 stores a service event channel's schema as the ``.srv`` text (request ``---``
    response, then its dependencies), which is not a message definition. The event message is
    ``ServiceEventInfo info, X_Request[<=1] request, X_Response[<=1] response``; the returned
    text says that, under names without ``_`` (``pkg/msg/XEvent``, ``pkg/XRequest``), because
    mcap-ros2-support's parser accepts only ``[A-Z][A-Za-z0-9]*`` message names.
    """
    pkg, _, name = split_type(type_name)
    base = name[:-len('_Event')] if name.endswith('_Event') else name
    head, sep, deps = srv_text.partition(f'\n{DEFINITION_DELIMITER}\n')
    request, dash, response = head.partition('\n---')
    if not dash and head.startswith('---'):
        request, response = '', head[3:]
    response = response.lstrip('-').lstrip('\n')
    try:
        path = find_interface_file('service_msgs/msg/ServiceEventInfo', '.msg', search_prefixes)
        info = path.read_text(encoding='utf-8') if path is not None else _SERVICE_EVENT_INFO
    except OSError:
        info = _SERVICE_EVENT_INFO
    info = info.replace('char[16] client_gid', 'uint8[16] client_gid')  # char is a uint8
    req, res = f'{pkg}/{base}Request', f'{pkg}/{base}Response'
    text = (f'service_msgs/ServiceEventInfo info\n{req}[<=1] request\n{res}[<=1] response\n'
            f'\n{DEFINITION_DELIMITER}\nMSG: service_msgs/ServiceEventInfo\n{info}'
            f'\n{DEFINITION_DELIMITER}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n'
            f'\n{DEFINITION_DELIMITER}\nMSG: {req}\n{request}\n'
            f'\n{DEFINITION_DELIMITER}\nMSG: {res}\n{response}\n')
    if sep:
        text += f'\n{DEFINITION_DELIMITER}\n' + deps
    return f'{pkg}/msg/{base}Event', text
