"""``rclpy.parameter``: the Parameter class and helpers of ROS 2 Jazzy's rclpy.

Semantics follow rclpy 7.1.x (Jazzy). The message classes (``rcl_interfaces/msg/Parameter``,
``ParameterValue``) are imported lazily so this module imports without the interface stubs.

Message arrays: the rosbags-based messages hold primitive sequences as numpy arrays;
:meth:`Parameter.get_parameter_value` fills them as numpy arrays and
:meth:`Parameter.from_parameter_msg` turns them back into what rclpy returns (``array.array``
for integer and double arrays, lists of ``bytes`` / ``bool`` / ``str`` otherwise).
"""

from __future__ import annotations

import array
from enum import Enum
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from collections.abc import Sequence

__all__ = [
    'PARAMETER_SEPARATOR_STRING',
    'Parameter',
    'get_parameter_value',
    'parameter_dict_from_yaml_file',
    'parameter_value_to_python',
]

PARAMETER_SEPARATOR_STRING = '.'

# rcl_interfaces/msg/ParameterType constants (fixed by the message definition).
_PARAMETER_NOT_SET = 0
_PARAMETER_BOOL = 1
_PARAMETER_INTEGER = 2
_PARAMETER_DOUBLE = 3
_PARAMETER_STRING = 4
_PARAMETER_BYTE_ARRAY = 5
_PARAMETER_BOOL_ARRAY = 6
_PARAMETER_INTEGER_ARRAY = 7
_PARAMETER_DOUBLE_ARRAY = 8
_PARAMETER_STRING_ARRAY = 9


def _msg(name: str) -> Any:
    """Return the rcl_interfaces message class ``name`` (imported lazily)."""
    import rcl_interfaces.msg as rcl_msg

    return getattr(rcl_msg, name)


class Parameter:
    """A named, typed parameter value (rclpy's ``rclpy.parameter.Parameter``)."""

    class Type(Enum):
        """Parameter types; values are the ``rcl_interfaces/msg/ParameterType`` constants."""

        NOT_SET = _PARAMETER_NOT_SET
        BOOL = _PARAMETER_BOOL
        INTEGER = _PARAMETER_INTEGER
        DOUBLE = _PARAMETER_DOUBLE
        STRING = _PARAMETER_STRING
        BYTE_ARRAY = _PARAMETER_BYTE_ARRAY
        BOOL_ARRAY = _PARAMETER_BOOL_ARRAY
        INTEGER_ARRAY = _PARAMETER_INTEGER_ARRAY
        DOUBLE_ARRAY = _PARAMETER_DOUBLE_ARRAY
        STRING_ARRAY = _PARAMETER_STRING_ARRAY

        @classmethod
        def from_parameter_value(cls, parameter_value: Any) -> Parameter.Type:
            """Get a Parameter.Type from a given variable.

            Raises:
                TypeError: if the conversion to a type was not possible.
            """
            if parameter_value is None:
                return Parameter.Type.NOT_SET
            if isinstance(parameter_value, bool):
                return Parameter.Type.BOOL
            if isinstance(parameter_value, int):
                return Parameter.Type.INTEGER
            if isinstance(parameter_value, float):
                return Parameter.Type.DOUBLE
            if isinstance(parameter_value, str):
                return Parameter.Type.STRING
            if isinstance(parameter_value, list | tuple | array.array):
                if all(isinstance(v, bytes) for v in parameter_value):
                    return Parameter.Type.BYTE_ARRAY
                if all(isinstance(v, bool) for v in parameter_value):
                    return Parameter.Type.BOOL_ARRAY
                if all(isinstance(v, int) for v in parameter_value):
                    return Parameter.Type.INTEGER_ARRAY
                if all(isinstance(v, float) for v in parameter_value):
                    return Parameter.Type.DOUBLE_ARRAY
                if all(isinstance(v, str) for v in parameter_value):
                    return Parameter.Type.STRING_ARRAY
                raise TypeError(
                    'The given value is not a list of one of the allowed types'
                    f" '{parameter_value}'."
                )
            raise TypeError(f"The given value is not one of the allowed types '{parameter_value}'.")

        def check(self, parameter_value: Any) -> bool:
            """Return True if ``parameter_value`` agrees with this type."""
            t = Parameter.Type
            if self == t.NOT_SET:
                return parameter_value is None
            if self == t.BOOL:
                return isinstance(parameter_value, bool)
            if self == t.INTEGER:
                return isinstance(parameter_value, int)
            if self == t.DOUBLE:
                return isinstance(parameter_value, float)
            if self == t.STRING:
                return isinstance(parameter_value, str)
            if self == t.BYTE_ARRAY:
                return isinstance(parameter_value, list | tuple) and all(
                    isinstance(v, bytes) and len(v) == 1 for v in parameter_value
                )
            if self == t.BOOL_ARRAY:
                return isinstance(parameter_value, list | tuple) and all(
                    isinstance(v, bool) for v in parameter_value
                )
            if self == t.INTEGER_ARRAY:
                return isinstance(parameter_value, list | tuple | array.array) and all(
                    isinstance(v, int) for v in parameter_value
                )
            if self == t.DOUBLE_ARRAY:
                return isinstance(parameter_value, list | tuple | array.array) and all(
                    isinstance(v, float) for v in parameter_value
                )
            if self == t.STRING_ARRAY:
                return isinstance(parameter_value, list | tuple) and all(
                    isinstance(v, str) for v in parameter_value
                )
            return False

    @classmethod
    def from_parameter_msg(cls, param_msg: Any) -> Parameter:
        """Build a Parameter from an ``rcl_interfaces/msg/Parameter``."""
        type_ = Parameter.Type(int(param_msg.value.type))
        return cls(param_msg.name, type_, _value_from_msg(param_msg.value, type_))

    def __init__(self, name: str, type_: Parameter.Type | None = None, value: Any = None) -> None:
        if type_ is None:
            # Raises TypeError if no type can be inferred from the value.
            type_ = Parameter.Type.from_parameter_value(value)

        if not isinstance(type_, Parameter.Type):
            raise TypeError(f"type must be an instance of '{Parameter.Type!r}'")

        if not type_.check(value):
            raise ValueError(f"Type '{type_}' and value '{value}' do not agree")

        self._type_ = type_
        self._name = name
        self._value = value

    @property
    def name(self) -> str:
        """Name of the parameter (dotted for nested names)."""
        return self._name

    @property
    def type_(self) -> Parameter.Type:
        """Type of the parameter."""
        return self._type_

    @property
    def value(self) -> Any:
        """Python value of the parameter (None when NOT_SET)."""
        return self._value

    def __repr__(self) -> str:
        return f'Parameter(name={self._name!r}, type_={self._type_}, value={self._value!r})'

    def get_parameter_value(self) -> Any:
        """Return the value as an ``rcl_interfaces/msg/ParameterValue``."""
        return make_parameter_value(self.type_, self.value)

    def to_parameter_msg(self) -> Any:
        """Return the parameter as an ``rcl_interfaces/msg/Parameter``."""
        return _msg('Parameter')(name=self.name, value=self.get_parameter_value())


def _value_from_msg(value_msg: Any, type_: Parameter.Type) -> Any:
    """Python value of a ParameterValue message, in the types rclpy uses."""
    t = Parameter.Type
    if type_ == t.BOOL:
        return bool(value_msg.bool_value)
    if type_ == t.INTEGER:
        return int(value_msg.integer_value)
    if type_ == t.DOUBLE:
        return float(value_msg.double_value)
    if type_ == t.STRING:
        return str(value_msg.string_value)
    if type_ == t.BYTE_ARRAY:
        return [_to_byte(v) for v in value_msg.byte_array_value]
    if type_ == t.BOOL_ARRAY:
        return [bool(v) for v in value_msg.bool_array_value]
    if type_ == t.INTEGER_ARRAY:
        return array.array('q', [int(v) for v in value_msg.integer_array_value])
    if type_ == t.DOUBLE_ARRAY:
        return array.array('d', [float(v) for v in value_msg.double_array_value])
    if type_ == t.STRING_ARRAY:
        return [str(v) for v in value_msg.string_array_value]
    return None


def _to_byte(v: Any) -> bytes:
    """One element of a byte array as rclpy holds it: a ``bytes`` of length 1."""
    if isinstance(v, bytes | bytearray):
        return bytes(v[:1])
    return bytes([int(v) & 0xFF])


def _np_array(values: Sequence[Any], dtype: str) -> Any:
    import numpy as np

    return np.array(list(values), dtype=dtype)


def make_parameter_value(type_: Parameter.Type, value: Any) -> Any:
    """Build an ``rcl_interfaces/msg/ParameterValue`` holding ``value`` of ``type_``.

    Every field is passed explicitly (with numpy arrays for the primitive sequences), so the
    message serialises with rosbags as it is.
    """
    t = Parameter.Type
    fields: dict[str, Any] = {
        'type': type_.value,
        'bool_value': False,
        'integer_value': 0,
        'double_value': 0.0,
        'string_value': '',
        'byte_array_value': _np_array([], 'uint8'),
        'bool_array_value': _np_array([], 'bool'),
        'integer_array_value': _np_array([], 'int64'),
        'double_array_value': _np_array([], 'float64'),
        'string_array_value': [],
    }
    if type_ == t.BOOL:
        fields['bool_value'] = bool(value)
    elif type_ == t.INTEGER:
        fields['integer_value'] = int(value)
    elif type_ == t.DOUBLE:
        fields['double_value'] = float(value)
    elif type_ == t.STRING:
        fields['string_value'] = str(value)
    elif type_ == t.BYTE_ARRAY:
        fields['byte_array_value'] = _np_array([_to_byte(v)[0] for v in value], 'uint8')
    elif type_ == t.BOOL_ARRAY:
        fields['bool_array_value'] = _np_array([bool(v) for v in value], 'bool')
    elif type_ == t.INTEGER_ARRAY:
        fields['integer_array_value'] = _np_array([int(v) for v in value], 'int64')
    elif type_ == t.DOUBLE_ARRAY:
        fields['double_array_value'] = _np_array([float(v) for v in value], 'float64')
    elif type_ == t.STRING_ARRAY:
        fields['string_array_value'] = [str(v) for v in value]
    return _msg('ParameterValue')(**fields)


def get_parameter_value(string_value: str) -> Any:
    """Guess the type of a parameter from a string, as ``ros2 param set`` does (YAML 1.1).

    Returns:
        An ``rcl_interfaces/msg/ParameterValue``.
    """
    import yaml

    try:
        yaml_value = yaml.safe_load(string_value)
    except yaml.parser.ParserError:
        yaml_value = string_value
    except yaml.YAMLError:
        # rclpy only catches ParserError; a scanner error there escapes. Treat it as a string.
        yaml_value = string_value

    t = Parameter.Type
    if isinstance(yaml_value, bool):
        return make_parameter_value(t.BOOL, yaml_value)
    if isinstance(yaml_value, int):
        return make_parameter_value(t.INTEGER, yaml_value)
    if isinstance(yaml_value, float):
        return make_parameter_value(t.DOUBLE, yaml_value)
    if isinstance(yaml_value, list):
        if all(isinstance(v, bool) for v in yaml_value):
            return make_parameter_value(t.BOOL_ARRAY, yaml_value)
        if all(isinstance(v, int) for v in yaml_value):
            return make_parameter_value(t.INTEGER_ARRAY, yaml_value)
        if all(isinstance(v, float) for v in yaml_value):
            return make_parameter_value(t.DOUBLE_ARRAY, yaml_value)
        if all(isinstance(v, str) for v in yaml_value):
            return make_parameter_value(t.STRING_ARRAY, yaml_value)
        return make_parameter_value(t.STRING, string_value)
    return make_parameter_value(t.STRING, yaml_value if yaml_value is not None else string_value)


def parameter_value_to_python(parameter_value: Any) -> Any:
    """Get the Python value from an ``rcl_interfaces/msg/ParameterValue``.

    Returns None if the parameter is NOT_SET; arrays come back as lists.

    Raises:
        RuntimeError: if the member ``type`` has an unexpected value.
    """
    type_value = int(parameter_value.type)
    try:
        type_ = Parameter.Type(type_value)
    except ValueError:
        raise RuntimeError(f'unexpected parameter type {parameter_value.type}') from None
    value = _value_from_msg(parameter_value, type_)
    if isinstance(value, array.array):
        return list(value)
    return value


def parameter_dict_from_yaml_file(
    parameter_file: str,
    use_wildcard: bool = False,
    target_nodes: list[str] | None = None,
    namespace: str = '',
) -> dict[str, Any]:
    """Build a dict of ``rcl_interfaces/msg/Parameter`` messages from a YAML file.

    Loads all nodes' parameters if ``target_nodes`` is None or empty.

    Raises:
        RuntimeError: if a target node is not in the file, or the file is not a valid ROS
            parameter file.
    """
    import yaml

    with open(parameter_file, encoding='utf-8') as f:
        param_file = yaml.safe_load(f)
    if not isinstance(param_file, dict):
        raise RuntimeError(f'YAML file is not a valid ROS parameter file: {parameter_file}')
    param_keys: list[str] = []
    param_dict: dict[str, Any] = {}

    if use_wildcard and '/**' in param_file:
        param_keys.append('/**')

    if target_nodes:
        for n in target_nodes:
            if n not in param_file:
                raise RuntimeError(
                    f'Param file does not contain parameters for {n},'
                    f'only for nodes: {list(param_file.keys())} '
                )
            param_keys.append(n)
    else:
        # The wildcard key goes first so node-specific entries override it.
        param_keys.extend(k for k in param_file if k != '/**')

    if not param_keys:
        raise RuntimeError('Param file does not contain selected parameters')

    for n in param_keys:
        value = param_file[n]
        if not isinstance(value, dict) or 'ros__parameters' not in value:
            raise RuntimeError(f'YAML file is not a valid ROS parameter file for node {n}')
        param_dict.update(value['ros__parameters'])
    return _unpack_parameter_dict(namespace, param_dict)


def _unpack_parameter_dict(namespace: str, parameter_dict: dict[str, Any]) -> dict[str, Any]:
    """Flatten a parameter dictionary recursively into Parameter messages keyed by name."""
    parameters: dict[str, Any] = {}
    for param_name, param_value in parameter_dict.items():
        full_param_name = namespace + str(param_name)
        if isinstance(param_value, dict):
            parameters.update(
                _unpack_parameter_dict(
                    namespace=full_param_name + PARAMETER_SEPARATOR_STRING,
                    parameter_dict=param_value,
                )
            )
        else:
            parameters[full_param_name] = _msg('Parameter')(
                name=full_param_name, value=get_parameter_value(str(param_value))
            )
    return parameters
