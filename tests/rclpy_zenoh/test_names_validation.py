"""Name validation and expansion with rmw/rcl's rules and rclpy's exception messages."""

from __future__ import annotations

import pytest

from rclpy.exceptions import (
    InvalidNamespaceException,
    InvalidNodeNameException,
    InvalidServiceNameException,
    InvalidTopicNameException,
)
from rclpy_zenoh import names


def test_node_name_message_matches_rclpy() -> None:
    with pytest.raises(InvalidNodeNameException) as info:
        names.validate_node_name('bad-name')
    assert str(info.value) == (
        'Invalid node name: node name must not contain characters other than alphanumerics '
        "or '_':\n  'bad-name'\n      ^"
    )


@pytest.mark.parametrize(
    ('name', 'message', 'index'),
    [
        ('', 'node name must not be empty', 0),
        ('1abc', 'node name must not start with a number', 0),
        ('a/b', "node name must not contain characters other than alphanumerics or '_'", 1),
        ('x' * 256, "node name length should not exceed '255'", 254),
    ],
)
def test_node_name_errors(name: str, message: str, index: int) -> None:
    assert names.get_validation_error_for_node_name(name) == (message, index)


def test_valid_node_names() -> None:
    for name in ('talker', '_private', 'a1_b2', 'X' * 255):
        assert names.validate_node_name(name) is True


@pytest.mark.parametrize(
    ('ns', 'fragment'),
    [
        ('', 'namespace must not be empty'),
        ('ns', "namespace must be absolute, it must lead with a '/'"),
        ('/ns/', "namespace must not end with a '/', unless only a '/'"),
        ('/a//b', "namespace must not contain repeated '/'"),
        ('/a/1b', 'namespace must not have a token that starts with a number'),
        ('/a-b', "namespace must not contain characters other than alphanumerics, '_', or '/'"),
    ],
)
def test_namespace_errors(ns: str, fragment: str) -> None:
    with pytest.raises(InvalidNamespaceException, match=r'^Invalid namespace: ') as info:
        names.validate_namespace(ns)
    assert fragment in str(info.value)


def test_valid_namespaces() -> None:
    for ns in ('/', '/a', '/a/b_c/d1'):
        assert names.validate_namespace(ns) is True


@pytest.mark.parametrize(
    'name',
    ['chatter', '/chatter', '~/private', '~', 'a/b', '{node}/x', '/{ns}/y'],
)
def test_valid_relative_topic_names(name: str) -> None:
    assert names.validate_topic_name(name) is True


@pytest.mark.parametrize(
    ('name', 'fragment'),
    [
        ('', 'topic name must not be empty string'),
        ('1abc', 'topic name token must not start with a number'),
        ('a/', 'topic name must not end with a forward slash'),
        ('a-b', "topic name must not contain characters other than alphanumerics, '_', '~'"),
        ('a~b', "topic name must not have tilde '~' unless it is the first character"),
        ('~ab', "topic name must not have a tilde '~' that is not followed by a forward slash"),
        ('a/{b', 'unmatched (unbalanced) curly braces'),
        ('a/{1b}', 'substitution name must not start with a number'),
    ],
)
def test_topic_name_errors(name: str, fragment: str) -> None:
    with pytest.raises(InvalidTopicNameException) as info:
        names.validate_topic_name(name)
    assert fragment in str(info.value)


def test_service_name_errors_use_service_exception() -> None:
    with pytest.raises(InvalidServiceNameException, match=r'^Invalid service name: '):
        names.validate_topic_name('a b', is_service=True)


def test_full_topic_name_double_slash_is_an_error() -> None:
    with pytest.raises(InvalidTopicNameException, match="must not contain repeated '/'"):
        names.validate_full_topic_name('/a//b')


@pytest.mark.parametrize(
    ('name', 'node', 'ns', 'expected'),
    [
        ('chatter', 'n', '/', '/chatter'),
        ('chatter', 'n', '/ns', '/ns/chatter'),
        ('/abs', 'n', '/ns', '/abs'),
        ('~', 'n', '/', '/n'),
        ('~/x', 'n', '/', '/n/x'),
        ('~/x', 'n', '/a/b', '/a/b/n/x'),
        ('{node}/y', 'n', '/a', '/a/n/y'),
        ('{ns}/z', 'n', '/a', '/a/z'),
    ],
)
def test_expand_topic_name(name: str, node: str, ns: str, expected: str) -> None:
    assert names.expand_topic_name(name, node, ns) == expected


def test_expand_validates_inputs() -> None:
    with pytest.raises(InvalidNodeNameException):
        names.expand_topic_name('x', 'bad-node', '/')
    with pytest.raises(InvalidNamespaceException):
        names.expand_topic_name('x', 'n', 'relative')
    with pytest.raises(ValueError, match=r'unknown substitution: \{foo\}'):
        names.expand_topic_name('{foo}/x', 'n', '/')


def test_fully_qualified_name_and_normalize() -> None:
    assert names.fully_qualified_name('/', 'n') == '/n'
    assert names.fully_qualified_name('/a/b', 'n') == '/a/b/n'
    assert names.normalize_namespace('') == '/'
    assert names.normalize_namespace('a') == '/a'
