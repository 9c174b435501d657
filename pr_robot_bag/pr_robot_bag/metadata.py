"""
rosbag2's metadata in an MCAP file: QoS profiles of a channel (metadata version 9 strings),
the ``rosbag2`` BagMetadata record, and reading them back; no ROS import.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import json
import os
import re
from typing import Any, Iterable

from mcap.records import (
    Metadata,
)
import yaml

#: rosbag2 BagMetadata version written (Jazzy).
METADATA_VERSION = 9
# ----------------------------------------------------------------------------------------------
# QoS profiles (rosbag2 metadata version 9 encoding)
# ----------------------------------------------------------------------------------------------

#: rmw's RMW_DURATION_INFINITE in nanoseconds ({sec: 9223372036, nsec: 854775807}).
DURATION_INFINITE_NS = 2 ** 63 - 1


def _duration(ns: int) -> dict[str, int]:
    ns = int(ns)
    if ns < 0 or ns >= DURATION_INFINITE_NS:
        ns = DURATION_INFINITE_NS
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def qos_profile(history: str = 'unknown', depth: int = 0, reliability: str = 'reliable',
                durability: str = 'volatile', deadline_ns: int = 0, lifespan_ns: int = 0,
                liveliness: str = 'automatic', liveliness_lease_duration_ns: int = 0,
                avoid_ros_namespace_conventions: bool = False) -> dict[str, Any]:
    """
    Return one offered QoS profile as rosbag2 (metadata v9) serializes it.

    Policies are rmw's strings (``keep_last|keep_all|system_default|unknown``,
    ``reliable|best_effort|...``, ``volatile|transient_local|...``,
    ``automatic|manual_by_topic|...``); durations are nanoseconds, given as ``{sec, nsec}``,
    0 = unspecified. Every key is present, because rosbag2's decoder reads each one
    (``rosbag2_storage/src/rosbag2_storage/qos.cpp``). Endpoint info from DDS has history
    ``unknown`` and depth 0, which is what rosbag2 records too.
    """
    return {
        'history': str(history),
        'depth': int(depth),
        'reliability': str(reliability),
        'durability': str(durability),
        'deadline': _duration(deadline_ns),
        'lifespan': _duration(lifespan_ns),
        'liveliness': str(liveliness),
        'liveliness_lease_duration': _duration(liveliness_lease_duration_ns),
        'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions),
    }


def qos_profiles_yaml(profiles: list[dict[str, Any]]) -> str:
    """Return the ``offered_qos_profiles`` channel-metadata string: a YAML sequence of maps."""
    if not profiles:
        return ''
    return yaml.safe_dump(list(profiles), sort_keys=False, default_flow_style=False)


@dataclass
class TopicRecord:
    """What the writer knows about one recorded topic."""

    name: str
    type: str
    channel_id: int
    qos_profiles: list[dict[str, Any]] = field(default_factory=list)
    type_hash: str = ''
    count: int = 0


def bag_metadata(topics: Iterable[TopicRecord], file_name: str, start_ns: int, end_ns: int,
                 custom_data: dict[str, str] | None = None,
                 ros_distro: str | None = None) -> dict[str, Any]:
    """
    Return rosbag2's BagMetadata (version 9) as a plain dict, the ``serialized_metadata`` map.

    Mirrors ``rosbag2_storage/yaml.hpp``: in v9 each topic's ``offered_qos_profiles`` is a YAML
    sequence (in the channel metadata it is a string), and ``custom_data`` is a map of strings.
    """
    topics = list(topics)
    count = sum(t.count for t in topics)
    duration = max(0, end_ns - start_ns) if count else 0
    start = start_ns if count else 0
    return {
        'version': METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': int(duration)},
        'starting_time': {'nanoseconds_since_epoch': int(start)},
        'message_count': int(count),
        'topics_with_message_count': [{
            'topic_metadata': {
                'name': t.name,
                'type': t.type,
                'serialization_format': 'cdr',
                'offered_qos_profiles': list(t.qos_profiles),
                'type_description_hash': t.type_hash,
            },
            'message_count': int(t.count),
        } for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [{
            'path': file_name,
            'starting_time': {'nanoseconds_since_epoch': int(start)},
            'duration': {'nanoseconds': int(duration)},
            'message_count': int(count),
        }],
        'custom_data': {str(k): str(v) for k, v in (custom_data or {}).items()},
        'ros_distro': ros_distro if ros_distro is not None else os.environ.get('ROS_DISTRO',
                                                                                'jazzy'),
    }


def serialized_metadata(meta: dict[str, Any]) -> dict[str, str]:
    return {'serialized_metadata': yaml.safe_dump(meta, sort_keys=False)}


def parse_metadata_records(records: Iterable[Metadata]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for rec in records:
        if rec.name == 'rosbag2' and 'serialized_metadata' in rec.metadata:
            try:
                out['rosbag2'] = yaml.safe_load(rec.metadata['serialized_metadata']) or {}
            except yaml.YAMLError:
                out['rosbag2'] = {'unparsed': rec.metadata['serialized_metadata']}
            for k, v in rec.metadata.items():  # older bags: a separate ROS_DISTRO key
                if k != 'serialized_metadata':
                    out['rosbag2'][k] = v
        else:
            out[rec.name] = dict(rec.metadata)  # later records of a name replace earlier ones
    return out




# ----------------------------------------------------------------------------------------------
# Reading QoS profiles of any metadata version
# ----------------------------------------------------------------------------------------------

# rmw's enum values, as metadata versions <= 8 store the policies (rmw/types.h).
_V8_POLICIES = {
    'history': {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'},
    'reliability': {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                    4: 'best_available'},
    'durability': {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
                   4: 'best_available'},
    'liveliness': {0: 'system_default', 1: 'automatic', 2: 'manual_by_node',
                   3: 'manual_by_topic', 4: 'unknown', 5: 'best_available'},
}


# "Infinite" durations of Foxy's rmw implementations (Cyclone, Fast DDS, Connext), read as
# RMW_DURATION_INFINITE (rosbag2_storage/src/rosbag2_storage/qos.cpp).
_FOXY_INFINITE = {(9223372036, 854775807), (0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF)}


def parse_qos_profiles(value: Any) -> list[dict[str, Any]]:
    """
    Return offered QoS profiles as :func:`qos_profile` dicts from any rosbag2 encoding.

    ``value`` is a YAML string (channel metadata; a topic of metadata.yaml version <= 8) or a
    list (version 9); policies are rmw's integers (version <= 8) or strings (version 9), detected
    per profile as rosbag2's ``convert<rclcpp::QoS>::decode`` does. Missing or malformed parts
    give defaults; never raises.
    """
    if isinstance(value, str):
        try:
            value = yaml.safe_load(value) if value.strip() else []
        except yaml.YAMLError:
            return []
    if not isinstance(value, list):
        return []
    out = []
    for raw in value:
        if not isinstance(raw, dict):
            continue
        prof = qos_profile()
        for key, names in _V8_POLICIES.items():
            v = raw.get(key)
            if isinstance(v, bool):
                continue
            if isinstance(v, int):
                prof[key] = names.get(v, 'unknown')
            elif isinstance(v, str) and v:
                prof[key] = v.lower()
        try:
            prof['depth'] = int(raw.get('depth', 0) or 0)
        except (TypeError, ValueError):
            pass
        for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
            d = raw.get(key)
            if isinstance(d, dict):
                try:
                    t = (int(d.get('sec', 0)), int(d.get('nsec', 0)))
                except (TypeError, ValueError):
                    continue
                if t in _FOXY_INFINITE:  # as rosbag2's convert<rmw_time_t>::decode
                    t = (9223372036, 854775807)
                prof[key] = {'sec': t[0], 'nsec': t[1]}
        prof['avoid_ros_namespace_conventions'] = bool(
            raw.get('avoid_ros_namespace_conventions', False))
        out.append(prof)
    return out


def duration_ns(d: dict[str, int]) -> int:
    """``{sec, nsec}`` of a profile as integer nanoseconds (rmw's infinity kept as is)."""
    return int(d.get('sec', 0)) * 1_000_000_000 + int(d.get('nsec', 0))


# ----------------------------------------------------------------------------------------------
# metadata.yaml (as rosbag2's MetadataIo writes it with yaml-cpp)
# ----------------------------------------------------------------------------------------------

METADATA_FILENAME = 'metadata.yaml'
_PLAIN_SAFE = re.compile(r'^[A-Za-z0-9_./][A-Za-z0-9_./:+-]*$')


def _scalar(v: Any) -> str:
    if v is None:
        return '~'
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    s = str(v)
    # plain when yaml-cpp would write it plain and it reads back as the same string
    if _PLAIN_SAFE.match(s) and not isinstance(yaml.safe_load(s), (bool, int, float)) \
            and yaml.safe_load(s) == s:
        return s
    return json.dumps(s, ensure_ascii=False)  # a YAML double-quoted scalar


def _emit(node: Any, indent: int, lines: list[str]) -> None:
    pad = ' ' * indent
    if isinstance(node, dict):
        for k, v in node.items():
            if isinstance(v, dict) and v:
                lines.append(f'{pad}{k}:')
                _emit(v, indent + 2, lines)
            elif isinstance(v, list) and v:
                lines.append(f'{pad}{k}:')
                _emit(v, indent + 2, lines)
            elif isinstance(v, list):
                lines.append(f'{pad}{k}: []')
            elif isinstance(v, dict):
                lines.append(f'{pad}{k}: ~')  # yaml-cpp: an empty map node is null
            else:
                lines.append(f'{pad}{k}: {_scalar(v)}')
    elif isinstance(node, list):
        for item in node:
            if isinstance(item, (dict, list)) and item:
                sub: list[str] = []
                _emit(item, indent + 2, sub)
                sub[0] = f'{pad}- ' + sub[0][indent + 2:]
                lines.extend(sub)
            else:
                lines.append(f'{pad}- {_scalar(item)}')


def metadata_yaml(meta: dict[str, Any]) -> str:
    """
    Return ``metadata.yaml`` text for BagMetadata ``meta`` (:func:`bag_metadata`).

    The layout is yaml-cpp's block style as rosbag2 writes it (``rosbag2_bagfile_information``
    root, 2-space indent, sequences indented under their key, ``""`` for empty strings, ``~`` for
    an empty ``custom_data``); strings that would read back as numbers or booleans are quoted.
    """
    lines: list[str] = []
    _emit({'rosbag2_bagfile_information': meta}, 0, lines)
    return '\n'.join(lines) + '\n'


def read_metadata_yaml(path: str | os.PathLike) -> dict[str, Any]:
    """Return ``rosbag2_bagfile_information`` of a metadata.yaml; raises ValueError if unusable."""
    try:
        with open(path, encoding='utf-8') as f:
            doc = yaml.safe_load(f)
    except (OSError, yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ValueError(f'cannot read {path}: {str(exc).splitlines()[0]}') from None
    info = doc.get('rosbag2_bagfile_information') if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise ValueError(f'{path} has no rosbag2_bagfile_information map')
    return info
