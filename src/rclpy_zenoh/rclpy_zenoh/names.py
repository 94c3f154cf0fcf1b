"""Node, namespace and topic name validation and expansion (rmw / rcl rules of ROS 2 Jazzy).

The ``get_validation_error_for_*`` functions return ``(message, invalid_index)`` or None, with
the exact messages of rmw (``rmw/src/validate_*.c``) and rcl
(``rcl/src/rcl/validate_topic_name.c``); the ``validate_*`` functions raise the rclpy
exceptions built from them, as rclpy does.
"""

from __future__ import annotations

from rclpy.exceptions import (
    InvalidNamespaceException,
    InvalidNodeNameException,
    InvalidParameterException,
    InvalidServiceNameException,
    InvalidTopicNameException,
)

__all__ = [
    'NAMESPACE_MAX_LENGTH',
    'NODE_NAME_MAX_LENGTH',
    'TOPIC_MAX_NAME_LENGTH',
    'expand_topic_name',
    'fully_qualified_name',
    'get_validation_error_for_full_topic_name',
    'get_validation_error_for_namespace',
    'get_validation_error_for_node_name',
    'get_validation_error_for_topic_name',
    'normalize_namespace',
    'validate_full_topic_name',
    'validate_namespace',
    'validate_node_name',
    'validate_parameter_name',
    'validate_topic_name',
]

NODE_NAME_MAX_LENGTH = 255
TOPIC_MAX_NAME_LENGTH = 255 - 8  # rmw: 255 minus 8 reserved for prefixes
NAMESPACE_MAX_LENGTH = TOPIC_MAX_NAME_LENGTH - 2

_ALNUM = frozenset('abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789')
_DIGITS = frozenset('0123456789')

# Substitutions rcl_expand_topic_name knows without a user map.
_SUBSTITUTIONS_NODE = '{node}'
_SUBSTITUTIONS_NS = ('{ns}', '{namespace}')


def get_validation_error_for_node_name(node_name: str) -> tuple[str, int] | None:
    """rmw_validate_node_name: (message, index) when invalid, else None."""
    if not node_name:
        return ('node name must not be empty', 0)
    for i, c in enumerate(node_name):
        if c not in _ALNUM and c != '_':
            return (
                "node name must not contain characters other than alphanumerics or '_'",
                i,
            )
    if node_name[0] in _DIGITS:
        return ('node name must not start with a number', 0)
    if len(node_name) > NODE_NAME_MAX_LENGTH:
        return (
            f"node name length should not exceed '{NODE_NAME_MAX_LENGTH}'",
            NODE_NAME_MAX_LENGTH - 1,
        )
    return None


def _full_topic_error(name: str) -> tuple[int, int] | None:
    """rmw_validate_full_topic_name as (code, index); codes index _FULL_TOPIC_MESSAGES."""
    n = len(name)
    if n == 0:
        return (0, 0)
    if name[0] != '/':
        return (1, 0)
    if name[-1] == '/':
        return (2, n - 1)
    for i, c in enumerate(name):
        if c not in _ALNUM and c not in '_/':
            return (3, i)
    for i in range(n - 1):
        if name[i] == '/':
            if name[i + 1] == '/':
                return (4, i + 1)
            if name[i + 1] in _DIGITS:
                return (5, i + 1)
    if n > TOPIC_MAX_NAME_LENGTH:
        return (6, TOPIC_MAX_NAME_LENGTH - 1)
    return None


_FULL_TOPIC_MESSAGES = (
    'topic name must not be empty',
    "topic name must be absolute, it must lead with a '/'",
    "topic name must not end with a '/'",
    "topic name must not contain characters other than alphanumerics, '_', or '/'",
    "topic name must not contain repeated '/'",
    'topic name must not have a token that starts with a number',
    f"topic length should not exceed '{TOPIC_MAX_NAME_LENGTH}'",
)

_NAMESPACE_MESSAGES = (
    'namespace must not be empty',
    "namespace must be absolute, it must lead with a '/'",
    "namespace must not end with a '/', unless only a '/'",
    "namespace must not contain characters other than alphanumerics, '_', or '/'",
    "namespace must not contain repeated '/'",
    'namespace must not have a token that starts with a number',
)


def get_validation_error_for_full_topic_name(name: str) -> tuple[str, int] | None:
    """rmw_validate_full_topic_name: (message, index) when invalid, else None."""
    err = _full_topic_error(name)
    if err is None:
        return None
    return (_FULL_TOPIC_MESSAGES[err[0]], err[1])


def get_validation_error_for_namespace(namespace: str) -> tuple[str, int] | None:
    """rmw_validate_namespace: (message, index) when invalid, else None."""
    if namespace == '/':
        return None
    err = _full_topic_error(namespace)
    if err is not None and err[0] != 6:
        return (_NAMESPACE_MESSAGES[err[0]], err[1])
    if len(namespace) > NAMESPACE_MAX_LENGTH:
        return (
            f"namespace should not exceed '{NAMESPACE_MAX_LENGTH}'",
            NAMESPACE_MAX_LENGTH - 1,
        )
    return None


def get_validation_error_for_topic_name(name: str) -> tuple[str, int] | None:
    """rcl_validate_topic_name (relative names, '~', substitutions): (message, index) or None."""
    n = len(name)
    if n == 0:
        return ('topic name must not be empty string', 0)
    if name[0] in _DIGITS:
        return ('topic name token must not start with a number', 0)
    if name[-1] == '/':
        return ('topic name must not end with a forward slash', n - 1)
    subst_chars = "substitution name must not contain characters other than alphanumerics or '_'"
    in_brace = False
    brace_index = 0
    for i, c in enumerate(name):
        if c in _ALNUM:
            if c in _DIGITS and in_brace and i > 0 and i - 1 == brace_index:
                return ('substitution name must not start with a number', i)
        elif c == '_':
            pass
        elif c == '/':
            if in_brace:
                return (subst_chars, i)
        elif c == '~':
            if i != 0:
                return ("topic name must not have tilde '~' unless it is the first character", i)
        elif c == '{':
            brace_index = i
            if in_brace:
                return (subst_chars, i)
            in_brace = True
        elif c == '}':
            if not in_brace:
                return ("topic name must not have unmatched (unbalanced) curly braces '{}'", i)
            in_brace = False
        else:
            if in_brace:
                return (subst_chars, i)
            return (
                'topic name must not contain characters other than alphanumerics, '
                "'_', '~', '{', or '}'",
                i,
            )
    if in_brace:
        return ("topic name must not have unmatched (unbalanced) curly braces '{}'", brace_index)
    for i in range(n - 1):
        if name[i] == '/':
            if name[i + 1] in _DIGITS:
                return ('topic name token must not start with a number', i + 1)
        elif i == 1 and name[0] == '~':
            return (
                "topic name must not have a tilde '~' that is not followed by a forward slash '/'",
                1,
            )
    return None


def validate_node_name(node_name: str) -> bool:
    """Raise InvalidNodeNameException if ``node_name`` is invalid; return True otherwise."""
    result = get_validation_error_for_node_name(node_name)
    if result is None:
        return True
    raise InvalidNodeNameException(node_name, *result)


def validate_namespace(namespace: str) -> bool:
    """Raise InvalidNamespaceException unless ``namespace`` is a valid absolute namespace."""
    result = get_validation_error_for_namespace(namespace)
    if result is None:
        return True
    raise InvalidNamespaceException(namespace, *result)


def _raise_topic(name: str, result: tuple[str, int], is_service: bool) -> None:
    if is_service:
        raise InvalidServiceNameException(name, *result)
    raise InvalidTopicNameException(name, *result)


def validate_topic_name(name: str, *, is_service: bool = False) -> bool:
    """Validate a (possibly relative, unexpanded) topic or service name; True if valid."""
    result = get_validation_error_for_topic_name(name)
    if result is None:
        return True
    _raise_topic(name, result, is_service)
    return False  # unreachable


def validate_full_topic_name(name: str, *, is_service: bool = False) -> bool:
    """Validate a fully qualified, expanded topic or service name; True if valid."""
    result = get_validation_error_for_full_topic_name(name)
    if result is None:
        return True
    _raise_topic(name, result, is_service)
    return False  # unreachable


def validate_parameter_name(name: str) -> bool:
    """rclpy's parameter name check: only the empty name is invalid."""
    if not name:
        raise InvalidParameterException(name)
    return True


def normalize_namespace(namespace: str | None) -> str:
    """What rcl_node_init does to a namespace: '' -> '/', a relative one gets a leading '/'."""
    if not namespace:
        return '/'
    if not namespace.startswith('/'):
        return '/' + namespace
    return namespace


def fully_qualified_name(namespace: str, name: str) -> str:
    """Join a namespace and a node name: ('/', 'n') -> '/n', ('/a', 'n') -> '/a/n'."""
    namespace = normalize_namespace(namespace)
    return namespace + name if namespace.endswith('/') else f'{namespace}/{name}'


def _expand(name: str, node_name: str, node_namespace: str) -> str:
    """rcl_expand_topic_name on an already validated name (no user substitution map)."""
    has_subst = '{' in name
    if name.startswith('/') and not has_subst:
        return name
    out = name
    if name.startswith('~'):
        prefix = node_namespace if node_namespace == '/' else node_namespace + '/'
        out = prefix + node_name + name[1:]
    if has_subst:
        while '{' in out:
            start = out.index('{')
            end = out.index('}', start)
            token = out[start : end + 1]
            if token == _SUBSTITUTIONS_NODE:
                replacement = node_name
            elif token in _SUBSTITUTIONS_NS:
                replacement = node_namespace
            else:
                raise ValueError(f'unknown substitution: {token}')
            out = out.replace(token, replacement)
    if not out.startswith('/'):
        out = (node_namespace if node_namespace == '/' else node_namespace + '/') + out
    return out


def expand_topic_name(
    name: str, node_name: str, node_namespace: str, is_service: bool = False
) -> str:
    """Expand and validate a topic or service name against a node, as rclpy's Node does.

    Handles absolute names, relative names (prefixed with the namespace), the private
    ``~`` prefix and the ``{node}``, ``{ns}`` and ``{namespace}`` substitutions.

    Raises:
        InvalidNodeNameException, InvalidNamespaceException: bad node name or namespace.
        InvalidTopicNameException (InvalidServiceNameException if ``is_service``): the name
            is invalid before or after expansion.
        ValueError: an unknown substitution.
    """
    validate_node_name(node_name)
    validate_namespace(node_namespace)
    validate_topic_name(name, is_service=is_service)
    expanded = _expand(name, node_name, node_namespace)
    validate_full_topic_name(expanded, is_service=is_service)
    return expanded
