"""
The Python typesupport of a recorded type, found by its name (``pkg/msg/Type``): the message
class for publishing (``bag play``, the recorder) and rclpy's C deserialiser for decoding.
"""

from __future__ import annotations

import importlib

from pr_robot_bag.definitions import split_type


def message_class(type_name: str) -> type:
    """Import ``pkg/msg/Type`` (the Python typesupport) by name; raises ImportError."""
    pkg, ns, name = split_type(type_name)
    try:
        module = importlib.import_module(f'{pkg}.{ns}')
        return getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise ImportError(f'no Python typesupport for {type_name}: {exc}') from exc


def rclpy_decoder(type_name: str):
    """rclpy's C deserialiser for ``type_name`` if rclpy and its typesupport import, else None."""
    try:
        from rclpy.serialization import deserialize_message

        cls = message_class(type_name)
    except (ImportError, ValueError):
        return None
    return lambda data: deserialize_message(data, cls)
