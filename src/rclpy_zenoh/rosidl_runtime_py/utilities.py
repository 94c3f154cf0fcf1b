"""Interface look-ups by name, as rosidl_runtime_py.utilities (Jazzy)."""

from __future__ import annotations

from rclpy_zenoh.typesupport import (
    TypeSupportError,
    is_message_class,
    is_service_class,
    message_class,
    service_class,
)

__all__ = ['get_interface', 'get_message', 'get_service', 'is_message', 'is_service']


def _split(identifier: str) -> tuple[str, str, str]:
    parts = identifier.replace('.', '/').split('/')
    if len(parts) == 2:
        return parts[0], '', parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    msg = f"Invalid name '{identifier}'. Expected '<pkg>/<type>/<name>' or '<pkg>/<name>'."
    raise ValueError(msg)


def get_message(identifier: str) -> type:
    """Message class of ``'pkg/msg/Name'`` or ``'pkg/Name'``; ValueError when unknown."""
    pkg, _, name = _split(identifier)
    try:
        return message_class(f'{pkg}/msg/{name}')
    except TypeSupportError as err:
        raise ValueError(f"Expected a message type, got '{identifier}'") from err


def get_service(identifier: str) -> type:
    """Service class of ``'pkg/srv/Name'`` or ``'pkg/Name'``; ValueError when unknown."""
    pkg, _, name = _split(identifier)
    try:
        return service_class(f'{pkg}/srv/{name}')
    except TypeSupportError as err:
        raise ValueError(f"Expected a service type, got '{identifier}'") from err


def get_interface(identifier: str) -> type:
    """Message or service class by name."""
    _, kind, _ = _split(identifier)
    if kind == 'srv':
        return get_service(identifier)
    if kind == 'msg':
        return get_message(identifier)
    try:
        return get_message(identifier)
    except ValueError:
        return get_service(identifier)


def is_message(interface: object) -> bool:
    """True for a message class."""
    return is_message_class(interface)


def is_service(interface: object) -> bool:
    """True for a service class."""
    return is_service_class(interface)
