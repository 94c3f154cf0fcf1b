"""Type support: rclpy-like message classes over the rosbags ROS 2 Jazzy type store.

Every message type of the rosbags Jazzy store, and the Jazzy service types the store lacks
(registered from their ``.srv`` text, see :mod:`rclpy_zenoh._msg_srvdefs`), gets a class that
behaves like an rclpy generated message: keyword constructor with every field defaulted (the
``.msg`` defaults, e.g. ``Quaternion.w == 1.0``), constants as class attributes, ``__slots__``
(``'_x'``, ...) behind type-checked properties, ``==`` field by field, rclpy's ``repr`` and
``get_fields_and_field_types()``.

Field values:

- ``float32``/``float64``: ``float`` (ints are accepted and converted); integers: ``int`` with
  a range check; ``bool``: ``bool``; ``string``: ``str`` (bound checked); ``byte``: ``bytes`` of
  length 1 (as rclpy); ``char``: ``int`` in [0, 255] (``.msg`` char is uint8 in ROS 2).
- Arrays and sequences of numbers (also ``char``): ``numpy.ndarray`` (rclpy uses numpy for
  fixed arrays and ``array.array`` for sequences; numpy is used for both here, for speed).
  Assignment accepts lists, tuples, ``bytes``, ``array.array`` and numpy arrays; a numpy array
  of the right dtype is stored as is (not copied; an n-d array is flattened to a view), others
  are converted once. Fixed-size arrays check their length, bounded sequences their bound.
- Arrays/sequences of ``bool``: list of bool; of ``byte``: list of 1-byte ``bytes`` (as rclpy);
  of strings: list of str; of messages: list of message instances.

A wrong type raises :class:`MessageFieldTypeError` (a ``TypeError`` and an ``AssertionError``,
so code written against rclpy's asserts still catches it); an out-of-range value or a wrong
length raises :class:`MessageFieldValueError` (``ValueError`` and ``AssertionError``).

Serialization is CDR (XCDR1, little-endian, 4-byte header) by rosbags' generated code running
directly on these objects, byte-identical to ``typestore.serialize_cdr`` of the same content.
"""

from __future__ import annotations

import array
import dataclasses
import hashlib
import json
import math
import sys
import threading
from collections import OrderedDict
from collections.abc import Callable, Iterable
from operator import attrgetter
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = [
    'RIHS01_CHAR_AS_UINT8',
    'RIHS01_JSON_SEPARATORS',
    'SERVICE_HASH_LAYOUT',
    'DeserializationError',
    'MessageFieldTypeError',
    'MessageFieldValueError',
    'TypeSupportError',
    'check_message_type',
    'dds_type_name',
    'deserialize',
    'get_typestore',
    'is_message_class',
    'is_service_class',
    'message_class',
    'message_definition',
    'message_to_ordereddict',
    'message_to_yaml',
    'message_to_yaml_dict',
    'message_type_names',
    'normalize_type_name',
    'serialize',
    'service_class',
    'service_type_names',
    'set_message_fields',
    'type_hash',
    'type_name',
]

# --- Type hashing (REP-2011 RIHS01) -------------------------------------------------------------
# JSON separators of the hashed type description. (', ', ': ') reproduces the Jazzy hashes seen
# on real rmw_zenoh graphs (std_msgs/msg/String -> RIHS01_df668c74...) and rosbags' own hashes.
RIHS01_JSON_SEPARATORS: tuple[str, str] = (', ', ': ')
# rosidl converts a .msg ``char`` to IDL ``uint8`` before hashing, so its field type id is
# UINT8 (3), not CHAR (13) as rosbags 0.11.9 assumes. Checked against generated rosidl headers
# (service_msgs/ServiceEventInfo inside std_srvs/srv/Trigger_Event) of a newer distro;
# UNCONFIRMED on a live Jazzy install. Affects std_msgs/Char, rmw_dds_common/Gid (and users),
# service_msgs/ServiceEventInfo and so every service type hash.
RIHS01_CHAR_AS_UINT8: bool = True
# Hashed layout of a service type ``pkg/srv/S``: a struct with fields request_message
# (S_Request), response_message (S_Response), event_message (S_Event: info
# service_msgs/ServiceEventInfo, request sequence<S_Request, 1>, response sequence<S_Response, 1>).
# Checked against rosidl's std_srvs/srv/Trigger hash (same layout, other separators).
SERVICE_HASH_LAYOUT: tuple[str, ...] = ('request_message', 'response_message', 'event_message')

_EMPTY_MEMBER = 'structure_needs_at_least_one_member'
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4  # rosbags.interfaces.Nodetype values

_INT_RANGES: dict[str, tuple[int, int]] = {
    'int8': (-(2**7), 2**7 - 1),
    'uint8': (0, 2**8 - 1),
    'char': (0, 2**8 - 1),
    'int16': (-(2**15), 2**15 - 1),
    'uint16': (0, 2**16 - 1),
    'int32': (-(2**31), 2**31 - 1),
    'uint32': (0, 2**32 - 1),
    'int64': (-(2**63), 2**63 - 1),
    'uint64': (0, 2**64 - 1),
}
_FLOAT_MAX = {'float32': 3.4028234663852886e38, 'float64': sys.float_info.max}
_DTYPES: dict[str, Any] = {
    'int8': np.int8,
    'uint8': np.uint8,
    'char': np.uint8,
    'int16': np.int16,
    'uint16': np.uint16,
    'int32': np.int32,
    'uint32': np.uint32,
    'int64': np.int64,
    'uint64': np.uint64,
    'float32': np.float32,
    'float64': np.float64,
}
_RCLPY_TYPE = {'float64': 'double', 'float32': 'float', 'bool': 'boolean', 'byte': 'octet'}
_RCLPY_TYPE['char'] = 'uint8'
_HASH_TYPE_IDS = {
    'int8': 2,
    'uint8': 3,
    'int16': 4,
    'uint16': 5,
    'int32': 6,
    'uint32': 7,
    'int64': 8,
    'uint64': 9,
    'float32': 10,
    'float64': 11,
    'float128': 12,
    'char': 13,
    'bool': 15,
    'byte': 16,
    'string': 17,
    'bounded_string': 21,
}
# Non-zero .msg defaults of the Jazzy store types (rosbags drops default values). Read from the
# jazzy branches of ros2/common_interfaces and ros2/rcl_interfaces; the other packages of the
# store (tf2_msgs, rosbag2_interfaces, rmw_dds_common, unique_identifier_msgs) have none that
# were seen: UNCONFIRMED for those.
_MSG_DEFAULTS: dict[str, dict[str, Any]] = {
    'geometry_msgs/msg/Quaternion': {'w': 1.0},
    'sensor_msgs/msg/NavSatStatus': {'status': -2},
}


class TypeSupportError(ValueError):
    """An unknown or malformed interface type name."""


class DeserializationError(ValueError):
    """Bytes that are not a valid CDR encoding of the requested type."""


class MessageFieldTypeError(TypeError, AssertionError):
    """A message field was given a value of the wrong type (rclpy raises AssertionError)."""


class MessageFieldValueError(ValueError, AssertionError):
    """A message field was given an out-of-range value or a sequence of the wrong length."""


# --- Type stores ------------------------------------------------------------------------------

_LOCK = threading.RLock()
_PUBLIC_STORE: Typestore | None = None
_FAST_STORE: Typestore | None = None
_MSG_FIELDDEFS: dict[str, Any] | None = None
_SRV_TYPES: dict[str, Any] | None = None  # typename -> (consts, fields) for srv sub-messages
_SRV_DEFAULTS: dict[str, dict[str, Any]] = {}
_CLASSES: dict[str, type] = {}
_SERVICES: dict[str, type] = {}
_HASHES: dict[str, str] = {}


def _msg_fielddefs() -> dict[str, Any]:
    """Fielddefs of the Jazzy store messages (from the generated snapshot when it matches)."""
    global _MSG_FIELDDEFS
    if _MSG_FIELDDEFS is None:
        with _LOCK:
            if _MSG_FIELDDEFS is None:
                try:
                    from rclpy_zenoh._msg_fielddefs import FIELDDEFS
                except ImportError:  # snapshot not generated yet: read the store itself
                    from rosbags.typesys import Stores
                    from rosbags.typesys import get_typestore as rb_store

                    FIELDDEFS = dict(rb_store(Stores.ROS2_JAZZY).fielddefs)
                _MSG_FIELDDEFS = FIELDDEFS
    return _MSG_FIELDDEFS


def _qualify(text: str, pkg: str) -> str:
    """Turn relative type references of .srv lines into ``pkg/Name`` ones."""
    out = []
    for line in text.splitlines():
        stripped = line.strip()
        if stripped and stripped[0].isupper() and '=' not in stripped.split()[0]:
            stripped = f'{pkg}/{stripped}'
        out.append(stripped)
    return '\n'.join(out)


def _parse_msg(text: str, typename: str) -> tuple[Any, dict[str, Any]]:
    """Parse .msg text as ``typename``: (consts, fields) and the non-None field defaults."""
    from rosbags.typesys.base import create_field_desc, normalize_fieldname
    from rosbags.typesys.msg import MSGParser, normalize_type_ref

    pkg = typename.split('/')[0]
    # rosbags resolves relative names against the owner's parent: parse as pkg/msg/...
    fake = f'{pkg}/msg/{typename.rsplit("/", 1)[1]}'
    (message,) = MSGParser(f'MSG: {fake}\n{text}').specification()
    consts = [(c.name, c.typ.value, c.value) for c in message.constants]
    fields = [(f.name, create_field_desc(normalize_type_ref(fake, f.typ))) for f in message.fields]
    defaults = {normalize_fieldname(f.name): f.value for f in message.fields if f.value is not None}
    if not fields:
        fields = [(_EMPTY_MEMBER, (_BASE, ('uint8', 0)))]
    return (consts, fields), defaults


def _srv_types() -> dict[str, Any]:
    """Fielddefs of the registered service sub-messages (Request, Response, Event)."""
    global _SRV_TYPES
    if _SRV_TYPES is None:
        with _LOCK:
            if _SRV_TYPES is None:
                from rclpy_zenoh._msg_srvdefs import SRV_DEFINITIONS

                types: dict[str, Any] = {}
                for srv, text in SRV_DEFINITIONS.items():
                    pkg = srv.split('/')[0]
                    req_text, _, resp_text = text.partition('---')
                    for suffix, part in (('_Request', req_text), ('_Response', resp_text)):
                        name = srv + suffix
                        types[name], defaults = _parse_msg(_qualify(part, pkg), name)
                        if defaults:
                            _SRV_DEFAULTS[name] = defaults
                    types[srv + '_Event'] = (
                        [],
                        [
                            ('info', (_NAME, 'service_msgs/msg/ServiceEventInfo')),
                            ('request', (_SEQUENCE, ((_NAME, srv + '_Request'), 1))),
                            ('response', (_SEQUENCE, ((_NAME, srv + '_Response'), 1))),
                        ],
                    )
                _SRV_TYPES = types
    return _SRV_TYPES


def _fielddefs(typename: str) -> Any:
    """(consts, fields) of a message type name (normalized)."""
    defs = _msg_fielddefs().get(typename)
    if defs is None and '/srv/' in typename:
        defs = _srv_types().get(typename)
    if defs is None:
        msg = f'Unknown message type {typename!r}.'
        raise TypeSupportError(msg)
    return defs


def get_typestore() -> Typestore:
    """The rosbags Jazzy typestore with the Jazzy service types registered (cached).

    Its classes are rosbags' dataclasses, for rosbags' own APIs (bag writers and readers);
    use :func:`message_class` for rclpy-like classes.
    """
    global _PUBLIC_STORE
    if _PUBLIC_STORE is None:
        with _LOCK:
            if _PUBLIC_STORE is None:
                from rosbags.typesys import Stores
                from rosbags.typesys import get_typestore as rb_store

                store = rb_store(Stores.ROS2_JAZZY)
                store.register(dict(_srv_types()))
                _PUBLIC_STORE = store
    return _PUBLIC_STORE


class _Factories(dict):  # type: ignore[type-arg]
    """Lazy ``typename -> constructor`` map used by the fast store's deserializers."""

    def __missing__(self, typename: str) -> Callable[..., Any]:
        factory = message_class(typename)._from_values  # type: ignore[attr-defined]
        self[typename] = factory
        return factory


class _FieldDefs(dict):  # type: ignore[type-arg]
    """Lazy fielddefs map of the fast store (messages and service sub-messages)."""

    def __missing__(self, typename: str) -> Any:
        value = _fielddefs(typename)
        self[typename] = value
        return value


def _fast_store() -> Typestore:
    """Internal store whose generated (de)serializers build and read our classes."""
    global _FAST_STORE
    if _FAST_STORE is None:
        with _LOCK:
            if _FAST_STORE is None:
                from rosbags.typesys.store import Typestore

                class _FastStore(Typestore):
                    def get_msgdef(self, typename: str) -> Any:
                        msgdef = self.cache.get(typename)
                        if msgdef is None:
                            with _LOCK:
                                msgdef = super().get_msgdef(typename)
                                msgdef = _patch_msgdef(msgdef)
                                self.cache[typename] = msgdef
                        return msgdef

                store = _FastStore()
                store.fielddefs = _FieldDefs()
                store.types = _Factories()
                _FAST_STORE = store
    return _FAST_STORE


def _patch_msgdef(msgdef: Any) -> Any:
    """Wrap serializers of types whose rclpy field values differ from what rosbags packs."""
    cls = message_class(msgdef.name)
    adapters = cls._SERIALIZE_ADAPTERS  # type: ignore[attr-defined]
    if not adapters:
        return msgdef
    slots = [(s.name, s.name in adapters) for s in cls._SPECS]  # type: ignore[attr-defined]
    extra = {_EMPTY_MEMBER: 0} if cls._EMPTY else {}  # type: ignore[attr-defined]

    def adapt(message: Any) -> SimpleNamespace:
        values = dict(extra)
        for name, conv in slots:
            value = getattr(message, name)
            values[name] = adapters[name](value) if conv else value
        return SimpleNamespace(**values)

    def wrap(func: Callable[..., int]) -> Callable[..., int]:
        def serialize_cdr(rawdata: memoryview, pos: int, message: Any, typestore: Any) -> int:
            return func(rawdata, pos, adapt(message), typestore)

        return serialize_cdr

    return dataclasses.replace(
        msgdef,
        serialize_cdr_le=wrap(msgdef.serialize_cdr_le),
        serialize_cdr_be=wrap(msgdef.serialize_cdr_be),
    )


# --- Names ------------------------------------------------------------------------------------


def normalize_type_name(typename: str) -> str:
    """``'pkg/Name'``, ``'pkg/msg/Name'`` or ``'pkg.msg.Name'`` -> ``'pkg/msg/Name'``."""
    if not isinstance(typename, str):
        msg = f'Type name must be a str, got {typename!r}.'
        raise TypeSupportError(msg)
    parts = typename.replace('.', '/').split('/')
    if len(parts) == 2 and all(parts):
        return f'{parts[0]}/msg/{parts[1]}'
    if len(parts) == 3 and all(parts) and parts[1] in {'msg', 'srv', 'action'}:
        return '/'.join(parts)
    msg = f'Malformed interface type name {typename!r} (expected pkg/msg/Name).'
    raise TypeSupportError(msg)


def dds_type_name(typename: str) -> str:
    """``'pkg/msg/Name'`` -> ``'pkg::msg::dds_::Name_'`` (services: ``pkg::srv::dds_::Name_``)."""
    pkg, kind, name = normalize_type_name(typename).split('/')
    return f'{pkg}::{kind}::dds_::{name}_'


def type_name(cls_or_msg: Any) -> str:
    """``'pkg/msg/Name'`` of a message or service class, or of a message instance."""
    name = getattr(cls_or_msg, '_TYPE_NAME', None)
    if not isinstance(name, str):
        msg = f'{cls_or_msg!r} is not a message or service class.'
        raise TypeError(msg)
    return name


def is_message_class(obj: Any) -> bool:
    """True for a message class made here (service Request/Response classes included)."""
    return isinstance(obj, type) and issubclass(obj, _MessageBase) and obj is not _MessageBase


def is_service_class(obj: Any) -> bool:
    """True for a service class made here."""
    return isinstance(obj, type) and issubclass(obj, _ServiceBase) and obj is not _ServiceBase


def check_message_type(msg_type: Any) -> None:
    """Raise TypeError unless ``msg_type`` is a message class."""
    if not is_message_class(msg_type):
        msg = f'Expected a message class (e.g. std_msgs.msg.String), got {msg_type!r}.'
        raise TypeError(msg)


def message_type_names() -> list[str]:
    """Sorted names of every known message type (services' sub-messages included)."""
    return sorted({*_msg_fielddefs(), *_srv_types()})


def service_type_names() -> list[str]:
    """Sorted names of every known service type."""
    from rclpy_zenoh._msg_srvdefs import SRV_DEFINITIONS

    return sorted(SRV_DEFINITIONS)


# --- Hashes and definitions -------------------------------------------------------------------


def _hash_field(name: str, desc: Any, structs: dict[str, Any], lookup: Callable) -> dict:
    increment = capacity = string_capacity = 0
    nested = ''
    if desc[0] == _ARRAY:
        increment, capacity = 48, desc[1][1]
        typ, rest = desc[1][0]
    elif desc[0] == _SEQUENCE:
        increment, capacity = (96, desc[1][1]) if desc[1][1] else (144, 0)
        typ, rest = desc[1][0]
    else:
        typ, rest = desc
    if typ == _NAME:
        tid = increment + 1
        nested = rest
        _hash_struct(rest, structs, lookup)
    elif rest[0] == 'string' and rest[1]:
        string_capacity = rest[1]
        tid = increment + _HASH_TYPE_IDS['bounded_string']
    else:
        base = 'uint8' if rest[0] == 'char' and RIHS01_CHAR_AS_UINT8 else rest[0]
        tid = increment + _HASH_TYPE_IDS[base]
    return {
        'name': name,
        'type': {
            'type_id': tid,
            'capacity': capacity,
            'string_capacity': string_capacity,
            'nested_type_name': nested,
        },
    }


def _hash_struct(typename: str, structs: dict[str, Any], lookup: Callable) -> dict:
    if typename not in structs:
        structs[typename] = None  # guards recursion
        fields = lookup(typename)[1] or [(_EMPTY_MEMBER, (_BASE, ('uint8', 0)))]
        structs[typename] = {
            'type_name': typename,
            'fields': [_hash_field(n, d, structs, lookup) for n, d in fields],
        }
    return structs[typename]


def _service_struct(typename: str) -> Any:
    req, resp, event = SERVICE_HASH_LAYOUT
    return (
        [],
        [
            (req, (_NAME, typename + '_Request')),
            (resp, (_NAME, typename + '_Response')),
            (event, (_NAME, typename + '_Event')),
        ],
    )


def type_hash(typename: str) -> str:
    """RIHS01 type hash (``'RIHS01_<64 hex>'``) of a message or service type, as rosidl does."""
    typename = normalize_type_name(typename)
    cached = _HASHES.get(typename)
    if cached is not None:
        return cached
    srv = _is_service_name(typename)

    def lookup(name: str) -> Any:
        if srv and name == typename:
            return _service_struct(typename)
        return _fielddefs(name)

    structs: dict[str, Any] = {}
    top = _hash_struct(typename, structs, lookup)
    description = {
        'type_description': top,
        'referenced_type_descriptions': [v for k, v in sorted(structs.items()) if k != typename],
    }
    text = json.dumps(description, separators=RIHS01_JSON_SEPARATORS)
    value = f'RIHS01_{hashlib.sha256(text.encode()).hexdigest()}'
    _HASHES[typename] = value
    return value


def _is_service_name(typename: str) -> bool:
    if '/srv/' not in typename:
        return False
    from rclpy_zenoh._msg_srvdefs import SRV_DEFINITIONS

    return typename in SRV_DEFINITIONS


def message_definition(typename: str) -> tuple[str, str]:
    """(definition text, encoding) of a message type for bag files (rosbags' ros2msg text)."""
    typename = normalize_type_name(typename)
    text, _ = get_typestore().generate_msgdef(typename, ros_version=2)
    return text, 'ros2msg'


# --- Field specs ------------------------------------------------------------------------------


@dataclasses.dataclass
class _Spec:
    """One field of a message class."""

    name: str
    kind: str  # scalar | array | sequence
    base: str | None  # base type name, None for a nested message
    nested: str | None  # nested message type name
    size: int  # fixed array length or sequence bound (0: unbounded)
    str_bound: int  # string bound (0: unbounded)

    @property
    def category(self) -> str:
        if self.kind == 'scalar':
            return 'msg' if self.nested else self.base  # type: ignore[return-value]
        if self.nested:
            return 'list_msg'
        if self.base == 'string':
            return 'list_str'
        if self.base == 'bool':
            return 'list_bool'
        if self.base == 'byte':
            return 'list_byte'
        return 'ndarray'

    def rclpy_type(self) -> str:
        if self.nested:
            pkg, _, name = self.nested.split('/')
            inner = f'{pkg}/{name}'
        elif self.base == 'string':
            inner = f'string<={self.str_bound}' if self.str_bound else 'string'
        else:
            inner = _RCLPY_TYPE.get(self.base, self.base)  # type: ignore[arg-type]
        if self.kind == 'scalar':
            return inner
        if self.kind == 'array':
            return f'{inner}[{self.size}]'
        return f'sequence<{inner}, {self.size}>' if self.size else f'sequence<{inner}>'


def _spec(name: str, desc: Any) -> _Spec:
    kind = 'scalar'
    size = 0
    if desc[0] in (_ARRAY, _SEQUENCE):
        kind = 'array' if desc[0] == _ARRAY else 'sequence'
        desc, size = desc[1]
    if desc[0] == _NAME:
        return _Spec(name, kind, None, desc[1], size, 0)
    return _Spec(name, kind, desc[1][0], None, size, desc[1][1] or 0)


def _fail_type(spec: _Spec, value: Any) -> MessageFieldTypeError:
    return MessageFieldTypeError(
        f"The '{spec.name}' field must be of type '{spec.rclpy_type()}', "
        f'got {type(value).__name__}: {value!r:.80}'
    )


def _check_len(spec: _Spec, n: int) -> None:
    if spec.kind == 'array' and n != spec.size:
        msg = f"The '{spec.name}' field must have exactly {spec.size} elements, got {n}"
        raise MessageFieldValueError(msg)
    if spec.kind == 'sequence' and spec.size and n > spec.size:
        msg = f"The '{spec.name}' field must have at most {spec.size} elements, got {n}"
        raise MessageFieldValueError(msg)


def _scalar_converter(spec: _Spec) -> Callable[[Any], Any]:
    base = spec.base
    name = spec.name
    if base in _INT_RANGES:
        lo, hi = _INT_RANGES[base]

        def conv_int(value: Any) -> int:
            if not isinstance(value, int):
                if isinstance(value, np.integer):
                    value = int(value)
                elif base == 'char' and isinstance(value, str) and len(value) == 1:
                    value = ord(value)
                else:
                    raise _fail_type(spec, value)
            if not lo <= value <= hi:
                msg = f"The '{name}' field must be an integer in [{lo}, {hi}], got {value}"
                raise MessageFieldValueError(msg)
            return int(value)

        return conv_int
    if base in _FLOAT_MAX:
        fmax = _FLOAT_MAX[base]

        def conv_float(value: Any) -> float:
            if type(value) is not float:
                if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
                    value, bool
                ):
                    value = float(value)
                else:
                    raise _fail_type(spec, value)
            if (value < -fmax or value > fmax) and not math.isinf(value):
                msg = f"The '{name}' field must be a {base} in [{-fmax}, {fmax}], got {value}"
                raise MessageFieldValueError(msg)
            return value

        return conv_float
    if base == 'bool':

        def conv_bool(value: Any) -> bool:
            if isinstance(value, (bool, np.bool_)):
                return bool(value)
            raise _fail_type(spec, value)

        return conv_bool
    if base == 'string':
        bound = spec.str_bound

        def conv_str(value: Any) -> str:
            if not isinstance(value, str):
                raise _fail_type(spec, value)
            if bound and len(value) > bound:
                msg = f"The '{name}' field must be a string of at most {bound} characters"
                raise MessageFieldValueError(msg)
            return value

        return conv_str
    if base == 'byte':

        def conv_byte(value: Any) -> bytes:
            if isinstance(value, (bytes, bytearray)) and len(value) == 1:
                return bytes(value)
            if isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= 255:
                return bytes((value,))
            raise _fail_type(spec, value)

        return conv_byte
    msg = f'Unsupported base type {base!r} of field {name!r}.'
    raise TypeSupportError(msg)


def _ndarray_converter(spec: _Spec) -> Callable[[Any], np.ndarray]:
    dtype = np.dtype(_DTYPES[spec.base])  # type: ignore[index]
    is_int = dtype.kind in 'iu'
    base = spec.base

    def conv(value: Any) -> np.ndarray:
        if isinstance(value, np.ndarray):
            arr = value
        elif isinstance(value, (bytes, bytearray, memoryview)):
            if dtype.itemsize != 1:
                raise _fail_type(spec, value)
            arr = np.frombuffer(value, dtype=dtype).copy()
        elif isinstance(value, array.array):
            arr = np.array(value)
        elif isinstance(value, (list, tuple, range)) or (
            isinstance(value, Iterable) and not isinstance(value, (str, dict))
        ):
            try:
                arr = np.array(value if isinstance(value, (list, tuple)) else list(value))
            except (TypeError, ValueError) as err:
                raise _fail_type(spec, value) from err
            if arr.size == 0:
                arr = arr.astype(dtype)
        else:
            raise _fail_type(spec, value)
        if arr.dtype != dtype:
            kind = arr.dtype.kind
            if kind not in ('iu' if is_int else 'iuf') or (kind == 'b' and arr.size):
                raise _fail_type(spec, value)
            if arr.size:
                if is_int:
                    lo, hi = _INT_RANGES[base]  # type: ignore[index]
                    if arr.min() < lo or arr.max() > hi:
                        msg = f"The '{spec.name}' field values must be integers in [{lo}, {hi}]"
                        raise MessageFieldValueError(msg)
                elif base == 'float32':
                    finite = arr[np.isfinite(arr)]
                    if finite.size and np.abs(finite).max() > _FLOAT_MAX['float32']:
                        msg = f"The '{spec.name}' field values must be in the float32 range"
                        raise MessageFieldValueError(msg)
            arr = arr.astype(dtype)
        if arr.ndim != 1:
            arr = arr.reshape(-1)
        if not arr.flags.c_contiguous:
            arr = np.ascontiguousarray(arr)
        _check_len(spec, arr.shape[0])
        return arr

    return conv


def _list_converter(spec: _Spec) -> Callable[[Any], list]:
    cat = spec.category
    if cat == 'list_msg':
        nested = spec.nested

        def conv_msgs(value: Any) -> list:
            if isinstance(value, (str, bytes, dict)) or not isinstance(value, Iterable):
                raise _fail_type(spec, value)
            items = list(value)
            cls = message_class(nested)  # type: ignore[arg-type]
            for item in items:
                if type(item) is not cls and not isinstance(item, cls):
                    raise _fail_type(spec, item)
            _check_len(spec, len(items))
            return items

        return conv_msgs
    if cat == 'list_byte':

        def conv_bytes(value: Any) -> list:
            if isinstance(value, (bytes, bytearray, memoryview)):
                items = [bytes((b,)) for b in bytes(value)]
            elif isinstance(value, np.ndarray):
                items = [bytes((int(b) & 0xFF,)) for b in value.reshape(-1)]
            elif isinstance(value, Iterable) and not isinstance(value, str):
                items = [_scalar_converter(spec)(v) for v in value]
            else:
                raise _fail_type(spec, value)
            _check_len(spec, len(items))
            return items

        return conv_bytes
    item_conv = _scalar_converter(spec)

    def conv_list(value: Any) -> list:
        if isinstance(value, np.ndarray):
            value = value.tolist()
        if isinstance(value, (str, bytes, dict)) or not isinstance(value, Iterable):
            raise _fail_type(spec, value)
        items = [item_conv(v) for v in value]
        _check_len(spec, len(items))
        return items

    return conv_list


def _default_factory(spec: _Spec, default: Any) -> tuple[bool, Any]:
    """(is_factory, value_or_factory) of a field's default."""
    cat = spec.category
    if spec.kind == 'scalar':
        if cat == 'msg':
            return True, _lazy_ctor(spec.nested)  # type: ignore[arg-type]
        if default is not None:
            return False, _scalar_converter(spec)(default)
        zero = {'string': '', 'bool': False, 'byte': b'\x00'}
        if cat in zero:
            return False, zero[cat]
        return False, 0.0 if cat in _FLOAT_MAX else 0
    n = spec.size if spec.kind == 'array' else 0
    if default is not None:
        conv = _ndarray_converter(spec) if cat == 'ndarray' else _list_converter(spec)
        value = conv(default)
        if cat == 'ndarray':
            return True, value.copy
        return True, lambda: list(value)
    if cat == 'ndarray':
        dtype = _DTYPES[spec.base]  # type: ignore[index]
        return True, lambda: np.zeros(n, dtype=dtype)
    if cat == 'list_msg':
        ctor = _lazy_ctor(spec.nested)  # type: ignore[arg-type]
        return True, (lambda: [ctor() for _ in range(n)]) if n else list
    zero_item = {'list_str': '', 'list_bool': False, 'list_byte': b'\x00'}[cat]
    return True, (lambda: [zero_item] * n) if n else list


def _lazy_ctor(typename: str) -> Callable[[], Any]:
    holder: list[type] = []

    def make() -> Any:
        if not holder:
            holder.append(message_class(typename))
        return holder[0]()

    return make


def _serialize_adapter(spec: _Spec) -> Callable[[Any], Any] | None:
    """Converter from the rclpy value to what rosbags' generated code packs, if they differ."""
    cat = spec.category
    if cat == 'byte':
        return lambda v: v[0] - 256 if v[0] > 127 else v[0]
    if cat == 'list_bool':
        return lambda v: np.array(v, dtype=np.bool_)
    if cat == 'list_byte':
        return lambda v: np.frombuffer(b''.join(v), dtype=np.uint8)
    return None


def _deserialize_adapter(spec: _Spec) -> str | None:
    """Expression template turning a rosbags-decoded value ``{v}`` into the rclpy value."""
    cat = spec.category
    if cat == 'byte':
        return '_bytes(({v} & 255,))'
    if cat == 'list_bool':
        return '{v}.tolist()'
    if cat == 'list_byte':
        return '[_bytes((b,)) for b in {v}.view(_np.uint8).tolist()]'
    return None


# --- Message classes --------------------------------------------------------------------------


class _MessageBase:
    """Base of every generated message class."""

    __slots__ = ()
    _TYPE_NAME: str
    _DDS_TYPE_NAME: str
    _TYPE_HASH: str
    _SPECS: tuple[_Spec, ...]
    _EMPTY: bool
    _FIELDS_AND_TYPES: dict[str, str]

    def __init__(self, **kwargs: Any) -> None:  # replaced per class
        raise NotImplementedError

    @classmethod
    def get_fields_and_field_types(cls) -> dict[str, str]:
        """Field names and rclpy type strings, in .msg order."""
        return dict(cls._FIELDS_AND_TYPES)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, self.__class__):
            return False
        for spec in self._SPECS:
            mine = getattr(self, spec.name)
            theirs = getattr(other, spec.name)
            if isinstance(mine, np.ndarray) or isinstance(theirs, np.ndarray):
                if not np.array_equal(mine, theirs):
                    return False
            elif mine != theirs:
                return False
        return True

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        args = []
        for spec in self._SPECS:
            value = getattr(self, spec.name)
            if spec.kind == 'sequence' and isinstance(value, np.ndarray):
                text = repr(value.tolist()) if value.size else '[]'
            else:
                text = repr(value)
            args.append(f'{spec.name}={text}')
        module = type(self).__module__
        return f'{module}.{type(self).__name__}({", ".join(args)})'

    def __copy__(self) -> Any:
        new = object.__new__(type(self))
        for slot in type(self).__slots__:
            object.__setattr__(new, slot, getattr(self, slot))
        return new


def _make_class(typename: str) -> type:
    consts, fields = _fielddefs(typename)
    pkg, kind, name = typename.split('/')
    from rosbags.typesys.base import normalize_fieldname

    specs = [_spec(normalize_fieldname(n), d) for n, d in fields]
    empty = len(specs) == 1 and specs[0].name == _EMPTY_MEMBER
    all_specs = specs
    if empty:
        specs = []
    defaults = {**_MSG_DEFAULTS.get(typename, {}), **_SRV_DEFAULTS.get(typename, {})}

    ns: dict[str, Any] = {
        '__slots__': tuple(f'_{s.name}' for s in specs),
        '__module__': f'{pkg}.{kind}',
        '__qualname__': name,
        '__doc__': f'Message class for {typename} (rclpy_zenoh).',
        '_TYPE_NAME': typename,
        '_DDS_TYPE_NAME': dds_type_name(typename),
        '_SPECS': tuple(specs),
        '_EMPTY': empty,
        '_FIELDS_AND_TYPES': {s.name: s.rclpy_type() for s in specs},
        'SLOT_TYPES': tuple(s.rclpy_type() for s in specs),
    }
    for cname, ctype, cvalue in consts:
        ns[cname] = bytes((cvalue & 0xFF,)) if ctype == 'byte' else cvalue
    if empty:
        ns[_EMPTY_MEMBER] = 0

    gen_ns: dict[str, Any] = {'_new': object.__new__, '_bytes': bytes, '_np': np}
    init_lines = [
        'def __init__(self, **kwargs):',
        '    if kwargs:',
        '        _check_kwargs(kwargs)',
    ]
    adapters: dict[str, Callable[[Any], Any]] = {}
    for i, spec in enumerate(specs):
        cat = spec.category
        if spec.kind == 'scalar' and cat != 'msg':
            conv = _scalar_converter(spec)
        elif cat == 'ndarray':
            conv = _ndarray_converter(spec)
        elif cat == 'msg':
            conv = _msg_converter(spec)
        else:
            conv = _list_converter(spec)
        slot = f'_{spec.name}'
        ns[spec.name] = property(attrgetter(slot), _setter(slot, conv), doc=spec.rclpy_type())
        is_factory, default = _default_factory(spec, defaults.get(spec.name))
        gen_ns[f'_d{i}'] = default
        default_expr = f'_d{i}()' if is_factory else f'_d{i}'
        init_lines.append(
            f"    self.{slot} = _d{i}c(kwargs['{spec.name}']) "
            f"if kwargs and '{spec.name}' in kwargs else {default_expr}"
        )
        gen_ns[f'_d{i}c'] = conv
        if (adapter := _serialize_adapter(spec)) is not None:
            adapters[spec.name] = adapter
    if not specs:
        init_lines.append('    pass')
    allowed = frozenset(s.name for s in specs)

    def _check_kwargs(kwargs: dict[str, Any]) -> None:
        bad = kwargs.keys() - allowed
        if bad:
            msg = 'Invalid arguments passed to constructor: ' + ', '.join(sorted(bad))
            raise AssertionError(msg)

    gen_ns['_check_kwargs'] = _check_kwargs
    params = [f'v{i}' for i in range(len(all_specs))]
    fv_lines = [f'def _from_values({", ".join(params)}):', '    o = _new(_cls)']
    for i, spec in enumerate(specs):
        expr = _deserialize_adapter(spec)
        fv_lines.append(f'    o._{spec.name} = {expr.format(v=f"v{i}") if expr else f"v{i}"}')
    fv_lines.append('    return o')
    exec('\n'.join(init_lines) + '\n' + '\n'.join(fv_lines), gen_ns)
    ns['__init__'] = gen_ns['__init__']
    ns['_SERIALIZE_ADAPTERS'] = adapters
    cls = type(name, (_MessageBase,), ns)
    gen_ns['_cls'] = cls
    cls._from_values = staticmethod(gen_ns['_from_values'])  # type: ignore[attr-defined]
    return cls


def _setter(slot: str, conv: Callable[[Any], Any]) -> Callable[[Any, Any], None]:
    def setter(self: Any, value: Any) -> None:
        setattr(self, slot, conv(value))

    return setter


def _msg_converter(spec: _Spec) -> Callable[[Any], Any]:
    holder: list[type] = []

    def conv(value: Any) -> Any:
        if not holder:
            holder.append(message_class(spec.nested))  # type: ignore[arg-type]
        if type(value) is holder[0] or isinstance(value, holder[0]):
            return value
        raise _fail_type(spec, value)

    return conv


def message_class(typename: str) -> type:
    """The rclpy-like class of a message type (``'pkg/msg/Name'`` or ``'pkg/Name'``)."""
    cls = _CLASSES.get(typename)
    if cls is not None:
        return cls
    norm = normalize_type_name(typename)
    with _LOCK:
        cls = _CLASSES.get(norm)
        if cls is None:
            if _is_service_name(norm):
                msg = f'{norm!r} is a service type: use service_class().'
                raise TypeSupportError(msg)
            cls = _make_class(norm)
            cls._TYPE_HASH = type_hash(norm)  # type: ignore[attr-defined]
            _CLASSES[norm] = cls
        _CLASSES[typename] = cls
    return cls


class _ServiceBase:
    """Base of every generated service class."""

    Request: type
    Response: type
    Event: type
    _TYPE_NAME: str
    _DDS_TYPE_NAME: str
    _TYPE_HASH: str

    def __init__(self) -> None:
        msg = 'Service classes can not be instantiated'
        raise NotImplementedError(msg)


def service_class(typename: str) -> type:
    """The class of a service type (``'pkg/srv/Name'``) with ``.Request`` and ``.Response``."""
    cls = _SERVICES.get(typename)
    if cls is not None:
        return cls
    parts = typename.replace('.', '/').split('/') if isinstance(typename, str) else []
    norm = f'{parts[0]}/srv/{parts[1]}' if len(parts) == 2 else normalize_type_name(typename)
    if not _is_service_name(norm):
        msg = f'Unknown service type {typename!r}.'
        raise TypeSupportError(msg)
    with _LOCK:
        cls = _SERVICES.get(norm)
        if cls is None:
            pkg, kind, name = norm.split('/')
            cls = type(
                name,
                (_ServiceBase,),
                {
                    '__module__': f'{pkg}.{kind}',
                    '__qualname__': name,
                    '__doc__': f'Service class for {norm} (rclpy_zenoh).',
                    'Request': message_class(norm + '_Request'),
                    'Response': message_class(norm + '_Response'),
                    'Event': message_class(norm + '_Event'),
                    '_TYPE_NAME': norm,
                    '_DDS_TYPE_NAME': dds_type_name(norm),
                    '_TYPE_HASH': type_hash(norm),
                },
            )
            _SERVICES[norm] = cls
        _SERVICES[typename] = cls
    return cls


def _stub_getattr(module_name: str, attr: str) -> type:
    """Module ``__getattr__`` of the interface stub packages: build a class on first access."""
    if attr.startswith('__'):
        raise AttributeError(f'module {module_name!r} has no attribute {attr!r}')
    pkg, kind = module_name.split('.')
    typename = f'{pkg}/{kind}/{attr}'
    try:
        if kind == 'srv' and not attr.endswith(('_Request', '_Response', '_Event')):
            cls = service_class(typename)
        else:
            cls = message_class(typename)
    except TypeSupportError as err:
        raise AttributeError(f'module {module_name!r} has no attribute {attr!r}') from err
    setattr(sys.modules[module_name], attr, cls)
    return cls


# --- Serialization ----------------------------------------------------------------------------


def serialize(msg: Any) -> bytes:
    """CDR bytes (4-byte little-endian header) of a message instance."""
    try:
        typename = msg._TYPE_NAME
    except AttributeError:
        raise TypeError(f'Expected a message instance, got {type(msg).__name__}') from None
    store = _FAST_STORE or _fast_store()
    msgdef = store.get_msgdef(typename)
    try:
        size = 4 + msgdef.getsize_cdr(0, msg, store)
        buf = bytearray(size)
        buf[1] = 1
        msgdef.serialize_cdr_le(memoryview(buf)[4:], 0, msg, store)
    except Exception as err:  # rosbags raises bare struct/serde errors on bad values
        msg_text = f'Could not serialize {typename}: {err}'
        raise TypeSupportError(msg_text) from err
    return bytes(buf)


def deserialize(data: bytes | bytearray | memoryview, cls: type) -> Any:
    """Message instance of class ``cls`` from CDR bytes (with the 4-byte header)."""
    typename = getattr(cls, '_TYPE_NAME', None)
    if typename is None or not is_message_class(cls):
        raise TypeError(f'Expected a message class, got {cls!r}')
    # One writable copy: decoded numpy arrays are views into it, so they stay writable.
    raw = memoryview(bytearray(data))
    if len(raw) < 4 or raw[0] != 0 or raw[1] not in (0, 1):
        msg = f'Invalid or unsupported CDR encapsulation for {typename}.'
        raise DeserializationError(msg)
    store = _FAST_STORE or _fast_store()
    msgdef = store.get_msgdef(typename)
    func = msgdef.deserialize_cdr_le if raw[1] else msgdef.deserialize_cdr_be
    try:
        message, pos = func(raw[4:], 0, msgdef.cls, store)
    except Exception as err:  # struct.error, UnicodeDecodeError, ValueError, SerdeError
        msg = f'Could not deserialize {typename}: {err}'
        raise DeserializationError(msg) from err
    if pos + 4 + 3 < len(raw):
        msg = f'CDR message size mismatch for {typename}: {len(raw) - 4 - pos} extra bytes.'
        raise DeserializationError(msg)
    return message


# --- rosidl_runtime_py helpers ----------------------------------------------------------------


def _convert_value(value: Any, truncate_length: int | None, no_arr: bool, no_str: bool) -> Any:
    if is_message_class(type(value)):
        return message_to_ordereddict(
            value, truncate_length=truncate_length, no_arr=no_arr, no_str=no_str
        )
    if isinstance(value, bytes):
        text = ''.join(chr(c) for c in value)
        if truncate_length is not None and len(text) > truncate_length:
            text = text[:truncate_length] + '...'
        return text
    if isinstance(value, str):
        if no_str:
            return f'<string length: <{len(value)}>>'
        if truncate_length is not None and len(value) > truncate_length:
            return value[:truncate_length] + '...'
        return value
    if isinstance(value, (list, tuple, np.ndarray, array.array)):
        if no_arr and not isinstance(value, (list, tuple)):
            return f'<array type: {value.dtype if isinstance(value, np.ndarray) else "array"}>'
        items = value.tolist() if isinstance(value, (np.ndarray, array.array)) else list(value)
        truncated = truncate_length is not None and len(items) > truncate_length
        if truncated:
            items = items[:truncate_length]
        items = [_convert_value(v, truncate_length, no_arr, no_str) for v in items]
        if truncated:
            items.append('...')
        return items
    if isinstance(value, np.generic):
        return value.item()
    return value


def message_to_ordereddict(
    msg: Any,
    *,
    truncate_length: int | None = None,
    no_arr: bool = False,
    no_str: bool = False,
) -> OrderedDict:
    """Fields of a message as an OrderedDict of plain Python values (rosidl_runtime_py)."""
    d: OrderedDict = OrderedDict()
    for field in type(msg).get_fields_and_field_types():
        d[field] = _convert_value(getattr(msg, field), truncate_length, no_arr, no_str)
    return d


def message_to_yaml_dict(msg: Any, *, truncate_length: int | None = None) -> dict[str, Any]:
    """Fields of a message as nested plain dicts and lists (ready for yaml.safe_dump)."""

    def plain(value: Any) -> Any:
        if isinstance(value, OrderedDict):
            return {k: plain(v) for k, v in value.items()}
        if isinstance(value, list):
            return [plain(v) for v in value]
        return value

    return plain(message_to_ordereddict(msg, truncate_length=truncate_length))


def message_to_yaml(
    msg: Any,
    *,
    truncate_length: int | None = None,
    no_arr: bool = False,
    no_str: bool = False,
    flow_style: bool = False,
) -> str:
    """YAML text of a message, as ``ros2 topic echo`` prints it (rosidl_runtime_py)."""
    import yaml

    class _Dumper(yaml.SafeDumper):
        pass

    def represent_od(dumper: yaml.SafeDumper, data: OrderedDict) -> Any:
        return dumper.represent_mapping('tag:yaml.org,2002:map', data.items())

    _Dumper.add_representer(OrderedDict, represent_od)
    return yaml.dump(
        message_to_ordereddict(msg, truncate_length=truncate_length, no_arr=no_arr, no_str=no_str),
        Dumper=_Dumper,
        allow_unicode=True,
        width=sys.maxsize,
        default_flow_style=flow_style,
    )


def set_message_fields(msg: Any, values: dict[str, Any], **_ignored: Any) -> None:
    """Set fields of ``msg`` from a (YAML-loaded) dict, recursing into nested messages.

    Raises:
        AttributeError: a key names no field of the message.
        TypeError, ValueError: a value does not fit its field (MessageField*Error).
    """
    if not isinstance(values, dict):
        msg_text = f'Expected a dict of field values for {type(msg).__name__}, got {values!r}'
        raise TypeError(msg_text)
    specs = {s.name: s for s in type(msg)._SPECS}
    for field, value in values.items():
        spec = specs.get(field)
        if spec is None:
            raise AttributeError(f"'{type(msg).__name__}' object has no attribute '{field}'")
        cat = spec.category
        if cat == 'msg' and isinstance(value, dict):
            set_message_fields(getattr(msg, field), value)
            continue
        if cat == 'list_msg' and isinstance(value, (list, tuple)):
            cls = message_class(spec.nested)  # type: ignore[arg-type]
            items = []
            for item in value:
                if isinstance(item, dict):
                    new = cls()
                    set_message_fields(new, item)
                    items.append(new)
                else:
                    items.append(item)
            value = items
        elif spec.kind == 'scalar' and cat in _FLOAT_MAX and isinstance(value, str):
            value = float(value)
        elif spec.kind == 'scalar' and cat in _INT_RANGES and isinstance(value, str):
            value = int(value, 0)
        elif cat == 'bool' and isinstance(value, int):
            value = bool(value)
        setattr(msg, field, value)


def _names_in(package: str, kind: str) -> list[str]:
    """Names of the types of one stub module (for the generator and ``__dir__``)."""
    if kind == 'srv':
        return [t.rsplit('/', 1)[1] for t in service_type_names() if t.startswith(package + '/')]
    return [
        t.rsplit('/', 1)[1] for t in sorted(_msg_fielddefs()) if t.startswith(f'{package}/{kind}/')
    ]
