"""
The Python typesupport of a recorded type, found by its name (``pkg/msg/Type``): the message
class for publishing (``bag play``, the recorder) and rclpy's C deserialiser for decoding.

A type name comes from a bag or the graph, so it is never imported as such: only a type the
ament index lists as an interface of an installed ROS interface package
(:func:`pr_robot_bag.definitions.is_installed_interface`) is imported, as ``<pkg>.<ns>``
(``os/msg/system`` or ``pr_robot_bag.writer/...`` import nothing).
"""

from __future__ import annotations

import importlib

from pr_robot_bag.definitions import is_installed_interface, split_type


def message_class(type_name: str) -> type:
    """Import ``pkg/msg/Type`` (the Python typesupport) by name; raises ImportError."""
    try:
        pkg, ns, name = split_type(type_name)
    except ValueError as exc:
        raise ImportError(f'no Python typesupport for {type_name!r}: {exc} (not an installed '
                          'interface)') from None
    if not is_installed_interface(type_name):
        raise ImportError(f'no Python typesupport for {type_name}: not an interface of an '
                          'installed ROS package (ament index)')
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
