"""A node's parameters with the exact semantics of ROS 2 Jazzy's ``rclpy.node.Node``.

:class:`ParameterStore` holds what rclpy keeps in ``Node._parameters`` / ``_descriptors`` and
implements the parameter methods of ``Node`` line by line after rclpy 7.1.x (Jazzy): type
inference from defaults, statically typed uninitialised declarations, ``dynamic_typing``,
read-only and range checks, pre-set / on-set / post-set callbacks (newest first), atomic sets,
undeclared parameters, and a ``rcl_interfaces/msg/ParameterEvent`` for every successful
declare or set. The node delegates to it and passes two callables: ``now_msg()`` (the node
clock as ``builtin_interfaces/msg/Time``) and ``publish_event(event)``.

The ``handle_*`` methods are the six parameter services' callbacks, ``(request, response) ->
response``, as in ``rclpy/parameter_service.py``.
"""

from __future__ import annotations

import math
import threading
import warnings
from collections.abc import Callable
from typing import Any

from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterAlreadyDeclaredException,
    ParameterImmutableException,
    ParameterNotDeclaredException,
    ParameterUninitializedException,
)
from rclpy.parameter import PARAMETER_SEPARATOR_STRING, Parameter
from rclpy_zenoh.names import validate_parameter_name

__all__ = ['DEPTH_RECURSIVE', 'PARAM_REL_TOL', 'ParameterStore']

#: rcl_interfaces/srv/ListParameters DEPTH_RECURSIVE.
DEPTH_RECURSIVE = 0
#: Relative tolerance of floating point range checks (rclpy's Node.PARAM_REL_TOL).
PARAM_REL_TOL = 1e-6


def _msgs() -> Any:
    import rcl_interfaces.msg as rcl_msg

    return rcl_msg


def _result(successful: bool, reason: str = '') -> Any:
    return _msgs().SetParametersResult(successful=successful, reason=reason)


def _new_descriptor(**kwargs: Any) -> Any:
    return _msgs().ParameterDescriptor(**kwargs)


def _set_seq(msg: Any, field: str, values: list[Any]) -> None:
    """Assign a sequence field in the representation the message class uses."""
    current = getattr(msg, field, None)
    try:
        import numpy as np
    except ImportError:  # pragma: no cover - numpy is a dependency
        setattr(msg, field, list(values))
        return
    if isinstance(current, np.ndarray):
        setattr(msg, field, np.array(values, dtype=current.dtype))
    else:
        setattr(msg, field, list(values))


class ParameterStore:
    """The parameters of one node, with rclpy's Node parameter API.

    Args:
        node_fqn: fully qualified node name, the ``node`` of parameter events.
        overrides: initial values: name -> Parameter or plain value (already combined from
            global CLI, node cli_args and ``parameter_overrides``, later wins).
        allow_undeclared_parameters: as rclpy's Node option.
        automatically_declare_parameters_from_overrides: declare every override now.
        now_msg: returns the node clock's time as ``builtin_interfaces/msg/Time``.
        publish_event: publishes an ``rcl_interfaces/msg/ParameterEvent``.
    """

    PARAM_REL_TOL = PARAM_REL_TOL

    def __init__(
        self,
        node_fqn: str,
        *,
        overrides: dict[str, Any] | None = None,
        allow_undeclared_parameters: bool = False,
        automatically_declare_parameters_from_overrides: bool = False,
        now_msg: Callable[[], Any] | None = None,
        publish_event: Callable[[Any], None] | None = None,
    ) -> None:
        self._node_fqn = node_fqn
        self._parameters: dict[str, Parameter] = {}
        self._descriptors: dict[str, Any] = {}
        self._allow_undeclared_parameters = allow_undeclared_parameters
        self._pre_set_parameters_callbacks: list[Callable[[list[Parameter]], list[Parameter]]] = []
        self._on_set_parameters_callbacks: list[Callable[[list[Parameter]], Any]] = []
        self._post_set_parameters_callbacks: list[Callable[[list[Parameter]], None]] = []
        self._now_msg = now_msg
        self._publish_event = publish_event
        # Service callbacks may run on executor threads while user code declares parameters.
        self._lock = threading.RLock()
        self._parameter_overrides: dict[str, Parameter] = {}
        for name, value in (overrides or {}).items():
            self._parameter_overrides[name] = (
                value if isinstance(value, Parameter) else Parameter(name, value=value)
            )
        if automatically_declare_parameters_from_overrides:
            self.declare_parameters(
                '',
                [
                    (name, param.value, _new_descriptor())
                    for name, param in self._parameter_overrides.items()
                ],
                ignore_override=True,
            )

    # ------------------------------------------------------------------ properties

    @property
    def node_fqn(self) -> str:
        """The node's fully qualified name."""
        return self._node_fqn

    @property
    def parameter_overrides(self) -> dict[str, Parameter]:
        """The overrides (name -> Parameter); mutable like rclpy's ``_parameter_overrides``."""
        return self._parameter_overrides

    @property
    def allow_undeclared_parameters(self) -> bool:
        """Whether undeclared parameters may be set and read."""
        return self._allow_undeclared_parameters

    # ------------------------------------------------------------------ declare

    def declare_parameter(
        self,
        name: str,
        value: Any = None,
        descriptor: Any = None,
        ignore_override: bool = False,
    ) -> Parameter:
        """Declare and initialise a parameter; return it with its effective value.

        ``value`` may be a default (its type becomes the parameter's static type), a
        ``Parameter.Type`` (typed, uninitialised) or a ``ParameterValue`` message.

        Raises:
            ParameterAlreadyDeclaredException, InvalidParameterException,
            InvalidParameterTypeException (an override of another type),
            InvalidParameterValueException (a callback or the descriptor rejects it).
        """
        if value is None and descriptor is None:
            args: tuple[Any, ...] = (name,)
        else:
            descriptor = _new_descriptor() if descriptor is None else descriptor
            args = (name, value, descriptor)
        return self.declare_parameters('', [args], ignore_override)[0]

    def declare_parameters(
        self,
        namespace: str,
        parameters: list[tuple[Any, ...]],
        ignore_override: bool = False,
    ) -> list[Parameter]:
        """Declare ``namespace.name`` for each ``(name,)``, ``(name, Type)`` or
        ``(name, value, descriptor)`` tuple; return the declared parameters.
        """
        descriptor_cls = _msgs().ParameterDescriptor
        with self._lock:
            parameter_list: list[Parameter] = []
            descriptors: dict[str, Any] = {}
            for index, parameter_tuple in enumerate(parameters):
                if len(parameter_tuple) < 1 or len(parameter_tuple) > 3:
                    raise TypeError(
                        f'Invalid parameter tuple length at index {index} in parameters list: '
                        f'{parameter_tuple}; expecting length between 1 and 3'
                    )
                value = None
                name = parameter_tuple[0]
                if not isinstance(name, str):
                    raise TypeError(
                        f'First element {name} at index {index} in parameters list is not a str.'
                    )
                if namespace:
                    name = f'{namespace}.{name}'
                validate_parameter_name(name)

                second_arg = parameter_tuple[1] if len(parameter_tuple) > 1 else None
                descriptor = parameter_tuple[2] if len(parameter_tuple) > 2 else descriptor_cls()
                if not isinstance(descriptor, descriptor_cls):
                    raise TypeError(
                        f'Third element {descriptor} at index {index} in parameters list '
                        'is not a ParameterDescriptor.'
                    )
                if len(parameter_tuple) == 1:
                    warnings.warn(
                        f"when declaring parameter named '{name}', "
                        'declaring a parameter only providing its name is deprecated. '
                        'You have to either:\n'
                        '\t- Pass a name and a default value different to "PARAMETER NOT SET"'
                        ' (and optionally a descriptor).\n'
                        '\t- Pass a name and a parameter type.\n'
                        '\t- Pass a name and a descriptor with `dynamic_typing=True',
                        stacklevel=3,
                    )
                    descriptor.dynamic_typing = True

                if isinstance(second_arg, Parameter.Type):
                    if second_arg == Parameter.Type.NOT_SET:
                        raise ValueError(
                            f'Cannot declare parameter {{{name}}} as statically typed of type '
                            'NOT_SET'
                        )
                    if descriptor.dynamic_typing is True:
                        raise ValueError(
                            f'When declaring parameter {{{name}}} passing a descriptor with'
                            '`dynamic_typing=True` is not allowed when the parameter type is '
                            'provided'
                        )
                    descriptor.type = second_arg.value
                else:
                    value = second_arg
                    if _is_parameter_value_msg(value):
                        # rclpy stores a ParameterValue default as its Python value.
                        value = Parameter.from_parameter_msg(
                            _msgs().Parameter(name=name, value=value)
                        ).value
                    if not descriptor.dynamic_typing:
                        descriptor.type = Parameter.Type.from_parameter_value(value).value
                        if descriptor.type == Parameter.Type.NOT_SET.value:
                            raise ValueError(
                                'Cannot declare a statically typed parameter with default value '
                                'of type PARAMETER_NOT_SET'
                            )

                if not ignore_override and name in self._parameter_overrides:
                    value = self._parameter_overrides[name].value

                parameter_list.append(Parameter(name, value=value))
                descriptors[name] = descriptor

            already = [p.name for p in parameter_list if p.name in self._parameters]
            if any(already):
                raise ParameterAlreadyDeclaredException(already)

            self._declare_parameter_common(parameter_list, descriptors)
            return [self._parameters[p.name] for p in parameter_list]

    def _declare_parameter_common(
        self, parameter_list: list[Parameter], descriptors: dict[str, Any]
    ) -> list[Any]:
        results = []
        for param in parameter_list:
            result = self._set_parameters_atomically_common(
                [param], descriptors, allow_not_set_type=True
            )
            if not result.successful:
                if result.reason.startswith('Wrong parameter type'):
                    raise InvalidParameterTypeException(
                        param, Parameter.Type(descriptors[param.name].type).name
                    )
                raise InvalidParameterValueException(param.name, param.value, result.reason)
            results.append(result)
        return results

    def undeclare_parameter(self, name: str) -> None:
        """Undeclare a parameter (no callbacks, no event, as in rclpy).

        Raises:
            ParameterNotDeclaredException, ParameterImmutableException (read-only).
        """
        with self._lock:
            if not self.has_parameter(name):
                raise ParameterNotDeclaredException(name)
            if self._descriptors[name].read_only:
                raise ParameterImmutableException(name)
            del self._parameters[name]
            del self._descriptors[name]

    # ------------------------------------------------------------------ get

    def has_parameter(self, name: str) -> bool:
        """Return True if the parameter is declared."""
        return name in self._parameters

    def get_parameter_types(self, names: list[str]) -> list[Any]:
        """Types of several parameters (see :meth:`get_parameter_type`)."""
        if not all(isinstance(name, str) for name in names):
            raise TypeError('All names must be instances of type str')
        return [self.get_parameter_type(name) for name in names]

    def get_parameter_type(self, name: str) -> Any:
        """Type of a parameter.

        As in Jazzy rclpy this is the integer value (``type_.value``) for a declared
        parameter and ``Parameter.Type.NOT_SET`` for an undeclared one when allowed.
        """
        with self._lock:
            if self.has_parameter(name):
                return self._parameters[name].type_.value
            if self._allow_undeclared_parameters:
                return Parameter.Type.NOT_SET
            raise ParameterNotDeclaredException(name)

    def get_parameters(self, names: list[str]) -> list[Parameter]:
        """Several parameters (see :meth:`get_parameter`)."""
        if not all(isinstance(name, str) for name in names):
            raise TypeError('All names must be instances of type str')
        return [self.get_parameter(name) for name in names]

    def get_parameter(self, name: str) -> Parameter:
        """A declared parameter.

        Raises:
            ParameterNotDeclaredException: undeclared (and undeclared ones not allowed).
            ParameterUninitializedException: statically typed and never given a value.
        """
        with self._lock:
            if self.has_parameter(name):
                parameter = self._parameters[name]
                if (
                    parameter.type_ != Parameter.Type.NOT_SET
                    or self._descriptors[name].dynamic_typing
                ):
                    return parameter
                raise ParameterUninitializedException(name)
            if self._allow_undeclared_parameters:
                return Parameter(name, Parameter.Type.NOT_SET, None)
            raise ParameterNotDeclaredException(name)

    def get_parameter_or(self, name: str, alternative_value: Parameter | None = None) -> Parameter:
        """The parameter, or ``alternative_value`` (default: NOT_SET) if undeclared/unset."""
        if alternative_value is None:
            alternative_value = Parameter(name, Parameter.Type.NOT_SET)
        with self._lock:
            if not self.has_parameter(name):
                return alternative_value
            if self._parameters[name].type_ == Parameter.Type.NOT_SET:
                return alternative_value
            return self._parameters[name]

    def get_parameters_by_prefix(self, prefix: str) -> dict[str, Parameter]:
        """Parameters under ``prefix.`` keyed by the rest of their name ('' matches all).

        Values are Parameter objects, as rclpy returns them despite its annotation.
        """
        if prefix:
            prefix = prefix + PARAMETER_SEPARATOR_STRING
        with self._lock:
            return {
                name[len(prefix) :]: param
                for name, param in self._parameters.items()
                if name.startswith(prefix)
            }

    # ------------------------------------------------------------------ set

    def set_parameters(self, parameter_list: list[Parameter]) -> list[Any]:
        """Set each parameter in its own atomic set; one SetParametersResult each.

        Raises:
            ParameterNotDeclaredException: a parameter is undeclared (and not allowed); the
                ones before it stay set.
        """
        return [self._set_parameters_atomically([param]) for param in parameter_list]

    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> Any:
        """Set all parameters or none; one SetParametersResult."""
        return self._set_parameters_atomically(parameter_list)

    def _set_parameters_atomically(self, parameter_list: list[Parameter]) -> Any:
        with self._lock:
            modified = self._call_pre_set_parameters_callback(parameter_list)
            if modified is not None:
                parameter_list = modified
                if len(parameter_list) == 0:
                    return _result(
                        False,
                        'parameter list cannot be empty, this might be due to '
                        'pre_set_parameters_callback modifying the original parameters list.',
                    )
            self._check_undeclared_parameters(parameter_list)
            return self._set_parameters_atomically_common(parameter_list)

    def _set_parameters_atomically_common(
        self,
        parameter_list: list[Parameter],
        descriptors: dict[str, Any] | None = None,
        allow_not_set_type: bool = False,
    ) -> Any:
        if descriptors is not None:
            # New descriptors (declaration): no read-only check.
            result = self._apply_descriptors(parameter_list, descriptors, False)
        else:
            result = self._apply_descriptors(parameter_list, self._descriptors, True)
        if not result.successful:
            return result
        for callback in list(self._on_set_parameters_callbacks):
            result = callback(parameter_list)
            if not result.successful:
                return result
        result = _result(True)

        msgs = _msgs()
        event = msgs.ParameterEvent(
            stamp=self._stamp(), node=self._node_fqn,
            new_parameters=[], changed_parameters=[], deleted_parameters=[],
        )  # fmt: skip
        new_parameters: list[Any] = []
        changed_parameters: list[Any] = []
        deleted_parameters: list[Any] = []
        for param in parameter_list:
            if not allow_not_set_type and param.type_ == Parameter.Type.NOT_SET:
                # Setting NOT_SET undeclares the parameter.
                deleted_parameters.append(param.to_parameter_msg())
                self._parameters.pop(param.name, None)
                self._descriptors.pop(param.name, None)
            else:
                if descriptors is not None:
                    self._descriptors[param.name] = descriptors[param.name]
                elif param.name not in self._descriptors:
                    self._descriptors[param.name] = _new_descriptor(dynamic_typing=True)
                if self.get_parameter_or(param.name).type_ == Parameter.Type.NOT_SET:
                    new_parameters.append(param.to_parameter_msg())
                else:
                    changed_parameters.append(param.to_parameter_msg())
                self._parameters[param.name] = param
        event.new_parameters = new_parameters
        event.changed_parameters = changed_parameters
        event.deleted_parameters = deleted_parameters
        if self._publish_event is not None:
            self._publish_event(event)
        self._call_post_set_parameters_callback(parameter_list)
        return result

    def _stamp(self) -> Any:
        if self._now_msg is not None:
            return self._now_msg()
        import builtin_interfaces.msg

        return builtin_interfaces.msg.Time(sec=0, nanosec=0)

    def _check_undeclared_parameters(self, parameter_list: list[Parameter]) -> None:
        if not all(isinstance(parameter, Parameter) for parameter in parameter_list):
            raise TypeError(f"parameter must be instance of type '{Parameter!r}'")
        undeclared = [p.name for p in parameter_list if p.name not in self._parameters]
        if not self._allow_undeclared_parameters and undeclared:
            raise ParameterNotDeclaredException(undeclared)

    # ------------------------------------------------------------------ callbacks

    def _call_pre_set_parameters_callback(
        self, parameter_list: list[Parameter]
    ) -> list[Parameter] | None:
        if not self._pre_set_parameters_callbacks:
            return None
        modified: list[Parameter] = []
        for callback in list(self._pre_set_parameters_callbacks):
            modified.extend(callback(parameter_list))
        return modified

    def _call_post_set_parameters_callback(self, parameter_list: list[Parameter]) -> None:
        for callback in list(self._post_set_parameters_callbacks):
            callback(parameter_list)

    def add_pre_set_parameters_callback(
        self, callback: Callable[[list[Parameter]], list[Parameter]]
    ) -> None:
        """Add a callback run before validation of set_parameters* (may modify the list)."""
        self._pre_set_parameters_callbacks.insert(0, callback)

    def add_on_set_parameters_callback(self, callback: Callable[[list[Parameter]], Any]) -> None:
        """Add a validation callback (newest runs first), called on declare and set."""
        self._on_set_parameters_callbacks.insert(0, callback)

    def add_post_set_parameters_callback(self, callback: Callable[[list[Parameter]], None]) -> None:
        """Add a callback run after parameters were set (or declared) successfully."""
        self._post_set_parameters_callbacks.insert(0, callback)

    def remove_pre_set_parameters_callback(
        self, callback: Callable[[list[Parameter]], list[Parameter]]
    ) -> None:
        """Remove a pre-set callback; ValueError if absent."""
        self._pre_set_parameters_callbacks.remove(callback)

    def remove_on_set_parameters_callback(self, callback: Callable[[list[Parameter]], Any]) -> None:
        """Remove an on-set callback; ValueError if absent."""
        self._on_set_parameters_callbacks.remove(callback)

    def remove_post_set_parameters_callback(
        self, callback: Callable[[list[Parameter]], None]
    ) -> None:
        """Remove a post-set callback; ValueError if absent."""
        self._post_set_parameters_callbacks.remove(callback)

    # ------------------------------------------------------------------ descriptors

    def _apply_descriptors(
        self,
        parameter_list: list[Parameter],
        descriptors: dict[str, Any],
        check_read_only: bool = True,
    ) -> Any:
        for param in parameter_list:
            if param.name in descriptors:
                result = self._apply_descriptor(param, descriptors[param.name], check_read_only)
                if not result.successful:
                    return result
        return _result(True)

    def _apply_descriptor(
        self, parameter: Parameter, descriptor: Any = None, check_read_only: bool = True
    ) -> Any:
        if descriptor is None:
            descriptor = self.describe_parameter(parameter.name)
        else:
            descriptor.name = parameter.name

        if check_read_only and descriptor.read_only:
            return _result(False, f'Trying to set a read-only parameter: {parameter.name}.')

        if descriptor.dynamic_typing:
            descriptor.type = parameter.type_.value
        elif self.has_parameter(parameter.name) and parameter.type_ == Parameter.Type.NOT_SET:
            return _result(False, 'Static parameter cannot be undeclared')
        elif parameter.type_ != Parameter.Type.NOT_SET and parameter.type_.value != descriptor.type:
            return _result(
                False,
                'Wrong parameter type, expected '
                f"'{Parameter.Type(descriptor.type)}'"
                f" got '{parameter.type_}'",
            )

        if parameter.type_ == Parameter.Type.INTEGER and len(descriptor.integer_range):
            return self._apply_integer_range(parameter, descriptor.integer_range[0])
        if parameter.type_ == Parameter.Type.DOUBLE and len(descriptor.floating_point_range):
            return self._apply_floating_point_range(parameter, descriptor.floating_point_range[0])
        return _result(True)

    def _apply_integer_range(self, parameter: Parameter, integer_range: Any) -> Any:
        min_value = min(integer_range.from_value, integer_range.to_value)
        max_value = max(integer_range.from_value, integer_range.to_value)
        if parameter.value in (min_value, max_value):
            return _result(True)
        if not min_value < parameter.value < max_value:
            return _result(
                False,
                f'Parameter {parameter.name} out of range. '
                f'Min: {min_value}, Max: {max_value}, value: {parameter.value}',
            )
        if integer_range.step != 0 and (parameter.value - min_value) % integer_range.step != 0:
            return _result(
                False,
                f'The parameter value for {parameter.name} is not a valid step. '
                f'Min: {min_value}, max: {max_value}, value: {parameter.value}, '
                f'step: {integer_range.step}',
            )
        return _result(True)

    def _apply_floating_point_range(self, parameter: Parameter, fp_range: Any) -> Any:
        min_value = min(fp_range.from_value, fp_range.to_value)
        max_value = max(fp_range.from_value, fp_range.to_value)
        tol = self.PARAM_REL_TOL
        if math.isclose(parameter.value, min_value, rel_tol=tol) or math.isclose(
            parameter.value, max_value, rel_tol=tol
        ):
            return _result(True)
        if not min_value < parameter.value < max_value:
            return _result(
                False,
                f'Parameter {parameter.name} out of range '
                f'Min: {min_value}, Max: {max_value}, value: {parameter.value}',
            )
        if fp_range.step != 0.0:
            distance_int_steps = round((parameter.value - min_value) / fp_range.step)
            if not math.isclose(
                min_value + distance_int_steps * fp_range.step, parameter.value, rel_tol=tol
            ):
                return _result(
                    False,
                    f'The parameter value for {parameter.name} is not close enough to a valid '
                    f'step. Min: {min_value}, max: {max_value}, value: {parameter.value}, '
                    f'step: {fp_range.step}',
                )
        return _result(True)

    def describe_parameter(self, name: str) -> Any:
        """The ParameterDescriptor of a parameter (a default one if undeclared and allowed)."""
        with self._lock:
            try:
                return self._descriptors[name]
            except KeyError:
                if self._allow_undeclared_parameters:
                    return _new_descriptor()
                raise ParameterNotDeclaredException(name) from None

    def describe_parameters(self, names: list[str]) -> list[Any]:
        """Descriptors of several parameters."""
        return [self.describe_parameter(name) for name in names]

    def set_descriptor(self, name: str, descriptor: Any, alternative_value: Any = None) -> Any:
        """Replace a parameter's descriptor; return its (possibly new) ParameterValue.

        Raises:
            ParameterNotDeclaredException, ParameterImmutableException,
            InvalidParameterValueException (neither value fits the new descriptor).
        """
        with self._lock:
            if not self.has_parameter(name):
                if not self._allow_undeclared_parameters:
                    raise ParameterNotDeclaredException(name)
                return self.get_parameter(name).get_parameter_value()
            if self.describe_parameter(name).read_only:
                raise ParameterImmutableException(name)
            current = self.get_parameter(name)
            if alternative_value is None:
                alternative = current
            else:
                alternative = Parameter.from_parameter_msg(
                    _msgs().Parameter(name=name, value=alternative_value)
                )
            if not self._apply_descriptor_and_set(current, descriptor, False).successful:
                alt_result = self._apply_descriptor_and_set(alternative, descriptor, False)
                if not alt_result.successful:
                    raise InvalidParameterValueException(name, alternative.value, alt_result.reason)
            self._descriptors[name] = descriptor
            return self.get_parameter(name).get_parameter_value()

    def _apply_descriptor_and_set(
        self, parameter: Parameter, descriptor: Any = None, check_read_only: bool = True
    ) -> Any:
        result = self._apply_descriptor(parameter, descriptor, check_read_only)
        if result.successful:
            self._parameters[parameter.name] = parameter
        return result

    # ------------------------------------------------------------------ list

    def list_parameters(self, prefixes: list[str], depth: int) -> Any:
        """Names (and their prefixes) of the declared parameters, as rclpy lists them.

        ``depth`` counts name components; DEPTH_RECURSIVE (0) means unlimited.

        Returns:
            ``rcl_interfaces/msg/ListParametersResult``.
        """
        if not isinstance(prefixes, list):
            raise TypeError('The prefixes argument must be a list')
        if not all(isinstance(prefix, str) for prefix in prefixes):
            raise TypeError('All prefixes must be instances of type str')
        if not isinstance(depth, int):
            raise TypeError('The depth must be instance of type int')
        if depth < 0:
            raise ValueError('The depth must be greater than or equal to zero')

        sep = PARAMETER_SEPARATOR_STRING

        def separator_less_than_depth(s: str) -> bool:
            return s.count(sep) < depth

        recursive = len(prefixes) == 0 and depth == DEPTH_RECURSIVE
        result_names: list[str] = []
        result_prefixes: list[str] = []
        with self._lock:
            param_names = list(self._parameters.keys())
        for param_name in param_names:
            if not recursive:
                get_all = len(prefixes) == 0 and separator_less_than_depth(param_name)
                if not get_all:
                    prefix_matches = any(
                        param_name == prefix
                        or (
                            param_name.startswith(prefix + sep)
                            and (
                                depth == DEPTH_RECURSIVE
                                or separator_less_than_depth(param_name[len(prefix) + 1 :])
                            )
                        )
                        for prefix in prefixes
                    )
                    if not prefix_matches:
                        continue
            result_names.append(param_name)
            last_separator = param_name.rfind(sep)
            if last_separator != -1:
                prefix = param_name[:last_separator]
                if prefix not in result_prefixes:
                    result_prefixes.append(prefix)
        return _msgs().ListParametersResult(names=result_names, prefixes=result_prefixes)

    # ------------------------------------------------------------------ services

    def handle_describe_parameters(self, request: Any, response: Any) -> Any:
        """rcl_interfaces/srv/DescribeParameters: all descriptors, or none if one is unknown."""
        descriptors = []
        for name in request.names:
            try:
                descriptors.append(self.describe_parameter(name))
            except ParameterNotDeclaredException:
                descriptors = []
                break
        response.descriptors = descriptors
        return response

    def handle_get_parameters(self, request: Any, response: Any) -> Any:
        """rcl_interfaces/srv/GetParameters: all values, or none if one is unknown/unset."""
        values = []
        for name in request.names:
            try:
                values.append(self.get_parameter(name).get_parameter_value())
            except (ParameterNotDeclaredException, ParameterUninitializedException):
                values = []
                break
        response.values = values
        return response

    def handle_get_parameter_types(self, request: Any, response: Any) -> Any:
        """rcl_interfaces/srv/GetParameterTypes: all types, or none if one is unknown."""
        types: list[int] = []
        for name in request.names:
            try:
                value = self.get_parameter_type(name)
            except ParameterNotDeclaredException:
                types = []
                break
            types.append(value.value if isinstance(value, Parameter.Type) else int(value))
        _set_seq(response, 'types', types)
        return response

    def handle_list_parameters(self, request: Any, response: Any) -> Any:
        """rcl_interfaces/srv/ListParameters (prefixes, depth)."""
        try:
            response.result = self.list_parameters(list(request.prefixes), int(request.depth))
        except (TypeError, ValueError):
            response.result = _msgs().ListParametersResult(names=[], prefixes=[])
        return response

    def handle_set_parameters(self, request: Any, response: Any) -> Any:
        """rcl_interfaces/srv/SetParameters: one atomic set per parameter."""
        results = []
        for p in request.parameters:
            param = Parameter.from_parameter_msg(p)
            try:
                result = self.set_parameters_atomically([param])
            except ParameterNotDeclaredException as e:
                result = _result(False, str(e))
            results.append(result)
        response.results = results
        return response

    def handle_set_parameters_atomically(self, request: Any, response: Any) -> Any:
        """rcl_interfaces/srv/SetParametersAtomically: all or nothing."""
        try:
            response.result = self.set_parameters_atomically(
                [Parameter.from_parameter_msg(p) for p in request.parameters]
            )
        except ParameterNotDeclaredException as e:
            response.result = _result(False, str(e))
        return response


def _is_parameter_value_msg(value: Any) -> bool:
    """True for an rcl_interfaces/msg/ParameterValue instance."""
    if value is None or isinstance(value, bool | int | float | str | list | tuple):
        return False
    cls = type(value)
    name = getattr(cls, '_TYPE_NAME', None) or getattr(cls, '__msgtype__', None)
    if name is not None:
        return str(name) in ('rcl_interfaces/msg/ParameterValue', 'rcl_interfaces/ParameterValue')
    return cls.__name__ == 'ParameterValue' and hasattr(value, 'integer_array_value')
