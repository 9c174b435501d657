"""
rosbag2's metadata in an MCAP file: QoS profiles of a channel (metadata version 9 strings),
the ``rosbag2`` BagMetadata record, and reading them back; no ROS import.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import os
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


