"""ParameterStore: rclpy Node parameter semantics, events, and the parameter service handlers."""

from __future__ import annotations

import array

import pytest

from builtin_interfaces.msg import Time
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterEvent,
    SetParametersResult,
)
from rcl_interfaces.srv import (
    DescribeParameters,
    GetParameters,
    GetParameterTypes,
    ListParameters,
    SetParameters,
    SetParametersAtomically,
)
from rclpy.exceptions import (
    InvalidParameterException,
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterAlreadyDeclaredException,
    ParameterImmutableException,
    ParameterNotDeclaredException,
    ParameterUninitializedException,
)
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy_zenoh import typesupport
from rclpy_zenoh.parameters import ParameterStore


class Recorder:
    """Collects the parameter events a store publishes."""

    def __init__(self) -> None:
        self.events: list[ParameterEvent] = []

    def __call__(self, event: ParameterEvent) -> None:
        self.events.append(event)


def make_store(**kwargs: object) -> tuple[ParameterStore, Recorder]:
    rec = Recorder()
    store = ParameterStore(
        '/ns/node',
        now_msg=lambda: Time(sec=12, nanosec=34),
        publish_event=rec,
        **kwargs,  # type: ignore[arg-type]
    )
    return store, rec


def test_declare_infers_type_and_publishes_new_parameter() -> None:
    store, rec = make_store()
    param = store.declare_parameter('rate', 10.0)
    assert param.value == 10.0
    assert param.type_ == Parameter.Type.DOUBLE
    assert store.describe_parameter('rate').type == Parameter.Type.DOUBLE.value
    assert len(rec.events) == 1
    event = rec.events[0]
    assert event.node == '/ns/node'
    assert (event.stamp.sec, event.stamp.nanosec) == (12, 34)
    assert [p.name for p in event.new_parameters] == ['rate']
    assert list(event.changed_parameters) == []
    # The event serialises as the real message type.
    assert typesupport.deserialize(typesupport.serialize(event), ParameterEvent).node == '/ns/node'


def test_use_sim_time_declaration_like_a_node() -> None:
    store, _ = make_store()
    assert store.declare_parameter('use_sim_time', False).value is False
    assert store.list_parameters([], 0).names == ['use_sim_time']


def test_override_of_wrong_type_raises_rclpy_message() -> None:
    store, _ = make_store(overrides={'rate': 10})
    with pytest.raises(InvalidParameterTypeException) as info:
        store.declare_parameter('rate', 10.0)
    assert str(info.value) == (
        "Trying to set parameter 'rate' to '10' of type 'INTEGER', expecting type 'DOUBLE': rate"
    )


def test_override_wins_unless_ignored() -> None:
    store, _ = make_store(overrides={'rate': Parameter('rate', value=20.0), 'name': 'cli'})
    assert store.declare_parameter('rate', 10.0).value == 20.0
    assert store.declare_parameter('name', 'default', ignore_override=True).value == 'default'


def test_duplicate_and_invalid_declarations() -> None:
    store, _ = make_store()
    store.declare_parameter('a', 1)
    with pytest.raises(ParameterAlreadyDeclaredException, match=r"already declared: \['a'\]"):
        store.declare_parameter('a', 2)
    with pytest.raises(InvalidParameterException):
        store.declare_parameter('', 1)
    with pytest.raises(ValueError, match='PARAMETER_NOT_SET'):
        store.declare_parameter('b', None, ParameterDescriptor())
    with pytest.raises(ValueError, match='NOT_SET'):
        store.declare_parameter('c', Parameter.Type.NOT_SET)


def test_typed_uninitialised_parameter() -> None:
    store, _ = make_store()
    store.declare_parameter('gain', Parameter.Type.DOUBLE)
    assert store.has_parameter('gain')
    with pytest.raises(ParameterUninitializedException, match="'gain' is not initialized"):
        store.get_parameter('gain')
    assert store.get_parameter_or('gain', Parameter('gain', value=1.0)).value == 1.0
    [result] = store.set_parameters([Parameter('gain', value=1)])
    assert not result.successful
    assert result.reason == "Wrong parameter type, expected 'Type.DOUBLE' got 'Type.INTEGER'"
    assert store.set_parameters([Parameter('gain', value=2.0)])[0].successful
    assert store.get_parameter('gain').value == 2.0


def test_typed_declaration_uses_override() -> None:
    store, _ = make_store(overrides={'gain': 3.0})
    assert store.declare_parameter('gain', Parameter.Type.DOUBLE).value == 3.0


def test_undeclared_access() -> None:
    store, _ = make_store()
    with pytest.raises(ParameterNotDeclaredException, match='undeclared parameter'):
        store.get_parameter('missing')
    with pytest.raises(ParameterNotDeclaredException):
        store.set_parameters([Parameter('missing', value=1)])
    assert store.get_parameter_or('missing').type_ == Parameter.Type.NOT_SET
    allowed, rec = make_store(allow_undeclared_parameters=True)
    assert allowed.get_parameter('missing').type_ == Parameter.Type.NOT_SET
    assert allowed.set_parameters([Parameter('missing', value=1)])[0].successful
    assert allowed.describe_parameter('missing').dynamic_typing is True
    assert allowed.set_parameters([Parameter('missing', value='now a string')])[0].successful
    assert [p.name for p in rec.events[-1].changed_parameters] == ['missing']


def test_set_results_and_events() -> None:
    store, rec = make_store()
    store.declare_parameter('rate', 1.0)
    results = store.set_parameters([Parameter('rate', value=2.0), Parameter('rate', value=3)])
    assert isinstance(results[0], SetParametersResult)
    assert [r.successful for r in results] == [True, False]
    assert results[1].reason == "Wrong parameter type, expected 'Type.DOUBLE' got 'Type.INTEGER'"
    assert store.get_parameter('rate').value == 2.0
    assert [p.name for p in rec.events[-1].changed_parameters] == ['rate']
    assert len(rec.events) == 2  # declare + one successful set


def test_read_only() -> None:
    store, _ = make_store()
    store.declare_parameter('x', 1, ParameterDescriptor(read_only=True))
    [result] = store.set_parameters([Parameter('x', value=2)])
    assert not result.successful
    assert result.reason == 'Trying to set a read-only parameter: x.'
    with pytest.raises(ParameterImmutableException):
        store.undeclare_parameter('x')


def test_dynamic_typing_allows_type_change() -> None:
    store, _ = make_store()
    store.declare_parameter('any', 1, ParameterDescriptor(dynamic_typing=True))
    assert store.set_parameters([Parameter('any', value='text')])[0].successful
    assert store.get_parameter('any').value == 'text'
    assert store.describe_parameter('any').type == Parameter.Type.STRING.value


def test_integer_and_float_ranges() -> None:
    store, _ = make_store()
    int_range = IntegerRange(from_value=0, to_value=10, step=2)
    store.declare_parameter('i', 4, ParameterDescriptor(integer_range=[int_range]))
    assert store.set_parameters([Parameter('i', value=10)])[0].successful
    bad = store.set_parameters([Parameter('i', value=11), Parameter('i', value=3)])
    assert bad[0].reason == 'Parameter i out of range. Min: 0, Max: 10, value: 11'
    assert 'is not a valid step' in bad[1].reason
    fp = FloatingPointRange(from_value=0.0, to_value=1.0, step=0.25)
    store.declare_parameter('f', 0.5, ParameterDescriptor(floating_point_range=[fp]))
    assert store.set_parameters([Parameter('f', value=0.75)])[0].successful
    res = store.set_parameters([Parameter('f', value=0.3), Parameter('f', value=2.0)])
    assert 'not close enough to a valid step' in res[0].reason
    assert 'out of range' in res[1].reason
    with pytest.raises(InvalidParameterValueException, match='out of range'):
        store.declare_parameter('i2', 50, ParameterDescriptor(integer_range=[int_range]))


def test_on_set_callbacks_newest_first_and_reject() -> None:
    store, rec = make_store()
    calls: list[str] = []

    def first(params: list[Parameter]) -> SetParametersResult:
        calls.append('first')
        return SetParametersResult(successful=True)

    def second(params: list[Parameter]) -> SetParametersResult:
        calls.append('second')
        ok = all(p.value != 'bad' for p in params)
        return SetParametersResult(successful=ok, reason='' if ok else 'no bad values')

    store.add_on_set_parameters_callback(first)
    store.add_on_set_parameters_callback(second)
    store.declare_parameter('s', 'good')
    assert calls == ['second', 'first']
    [result] = store.set_parameters([Parameter('s', value='bad')])
    assert (result.successful, result.reason) == (False, 'no bad values')
    assert store.get_parameter('s').value == 'good'
    with pytest.raises(InvalidParameterValueException, match='no bad values'):
        store.declare_parameter('t', 'bad')
    assert not store.has_parameter('t')
    store.remove_on_set_parameters_callback(second)
    assert store.set_parameters([Parameter('s', value='bad')])[0].successful
    with pytest.raises(ValueError):
        store.remove_on_set_parameters_callback(second)
    assert len(rec.events) == 2


def test_pre_and_post_set_callbacks() -> None:
    store, _ = make_store()
    store.declare_parameter('a', 1)
    store.declare_parameter('b', 1)
    seen: list[list[str]] = []

    def pre(params: list[Parameter]) -> list[Parameter]:
        out = list(params)
        if any(p.name == 'a' for p in params):
            out.append(Parameter('b', value=100))
        return out

    store.add_pre_set_parameters_callback(pre)
    store.add_post_set_parameters_callback(lambda ps: seen.append([p.name for p in ps]))
    assert store.set_parameters([Parameter('a', value=5)])[0].successful
    assert store.get_parameter('b').value == 100
    assert seen == [['a', 'b']]
    store.remove_pre_set_parameters_callback(pre)
    store.add_pre_set_parameters_callback(lambda ps: [])
    [result] = store.set_parameters([Parameter('a', value=6)])
    assert not result.successful
    assert result.reason.startswith('parameter list cannot be empty')


def test_atomic_set_is_all_or_nothing() -> None:
    store, _ = make_store()
    store.declare_parameter('a', 1)
    store.declare_parameter('b', 'x')
    result = store.set_parameters_atomically([Parameter('a', value=2), Parameter('b', value=3)])
    assert not result.successful
    assert store.get_parameter('a').value == 1
    assert store.set_parameters_atomically(
        [Parameter('a', value=2), Parameter('b', value='y')]
    ).successful
    assert (store.get_parameter('a').value, store.get_parameter('b').value) == (2, 'y')


def test_not_set_undeclares_dynamic_parameters_only() -> None:
    store, rec = make_store(allow_undeclared_parameters=True)
    store.set_parameters([Parameter('dyn', value=1)])
    assert store.set_parameters([Parameter('dyn', Parameter.Type.NOT_SET)])[0].successful
    assert not store.has_parameter('dyn')
    assert [p.name for p in rec.events[-1].deleted_parameters] == ['dyn']
    store.declare_parameter('static', 1)
    [result] = store.set_parameters([Parameter('static', Parameter.Type.NOT_SET)])
    assert result.reason == 'Static parameter cannot be undeclared'


def test_declare_parameters_namespace_and_prefix_queries() -> None:
    store, _ = make_store()
    store.declare_parameters(
        'ctrl',
        [('kp', 1.0), ('ki', Parameter.Type.DOUBLE), ('mode', 'pid', ParameterDescriptor())],
    )
    store.declare_parameter('ctrl.limits.max', 5)
    assert store.has_parameter('ctrl.kp')
    by_prefix = store.get_parameters_by_prefix('ctrl')
    assert sorted(by_prefix) == ['ki', 'kp', 'limits.max', 'mode']
    assert by_prefix['kp'].value == 1.0
    assert store.get_parameter_types(['ctrl.kp', 'ctrl.mode']) == [3, 4]
    with pytest.raises(TypeError):
        store.declare_parameters('', [('a', 1, 'not a descriptor')])


def test_list_parameters_depth_and_prefixes() -> None:
    store, _ = make_store()
    for name in ('a', 'b.c', 'b.d.e', 'f.g'):
        store.declare_parameter(name, 1)
    all_params = store.list_parameters([], 0)
    assert list(all_params.names) == ['a', 'b.c', 'b.d.e', 'f.g']
    assert list(all_params.prefixes) == ['b', 'b.d', 'f']
    assert list(store.list_parameters([], 1).names) == ['a']
    assert list(store.list_parameters([], 2).names) == ['a', 'b.c', 'f.g']
    assert list(store.list_parameters(['b'], 0).names) == ['b.c', 'b.d.e']
    assert list(store.list_parameters(['b'], 1).names) == ['b.c']
    with pytest.raises(ValueError, match='greater than or equal to zero'):
        store.list_parameters([], -1)


def test_auto_declare_from_overrides() -> None:
    store, rec = make_store(
        overrides={'x': 1, 'y': [1.0, 2.0]},
        automatically_declare_parameters_from_overrides=True,
    )
    assert store.get_parameter('x').value == 1
    assert store.get_parameter('y').type_ == Parameter.Type.DOUBLE_ARRAY
    assert len(rec.events) == 2


def test_set_descriptor() -> None:
    store, _ = make_store()
    store.declare_parameter('i', 50)
    rng = IntegerRange(from_value=0, to_value=10, step=1)
    with pytest.raises(InvalidParameterValueException):
        store.set_descriptor('i', ParameterDescriptor(type=2, integer_range=[rng]))
    new_value = store.set_descriptor(
        'i',
        ParameterDescriptor(type=2, integer_range=[rng]),
        alternative_value=Parameter('i', value=5).get_parameter_value(),
    )
    assert parameter_value_to_python(new_value) == 5


def test_service_handlers() -> None:
    store, _ = make_store()
    store.declare_parameter('rate', 1.5)
    store.declare_parameter('ids', [1, 2])
    store.declare_parameter('nested.x', 'a')

    resp = store.handle_get_parameters(
        GetParameters.Request(names=['rate', 'ids']), GetParameters.Response()
    )
    assert [parameter_value_to_python(v) for v in resp.values] == [1.5, [1, 2]]
    resp = store.handle_get_parameters(
        GetParameters.Request(names=['rate', 'nope']), GetParameters.Response()
    )
    assert list(resp.values) == []

    resp = store.handle_get_parameter_types(
        GetParameterTypes.Request(names=['rate', 'nested.x']), GetParameterTypes.Response()
    )
    assert [int(t) for t in resp.types] == [3, 4]

    resp = store.handle_describe_parameters(
        DescribeParameters.Request(names=['ids']), DescribeParameters.Response()
    )
    assert [d.name for d in resp.descriptors] == ['ids']

    resp = store.handle_list_parameters(
        ListParameters.Request(prefixes=['nested'], depth=0), ListParameters.Response()
    )
    assert list(resp.result.names) == ['nested.x']

    request = SetParameters.Request(
        parameters=[
            Parameter('rate', value=2.5).to_parameter_msg(),
            Parameter('rate', value='wrong').to_parameter_msg(),
            Parameter('nope', value=1).to_parameter_msg(),
        ]
    )
    resp = store.handle_set_parameters(request, SetParameters.Response())
    assert [r.successful for r in resp.results] == [True, False, False]
    assert 'undeclared parameter' in resp.results[2].reason
    assert store.get_parameter('rate').value == 2.5

    request = SetParametersAtomically.Request(
        parameters=[
            Parameter('ids', value=[3, 4, 5]).to_parameter_msg(),
            Parameter('nested.x', value='b').to_parameter_msg(),
        ]
    )
    resp = store.handle_set_parameters_atomically(request, SetParametersAtomically.Response())
    assert resp.result.successful
    assert store.get_parameter('ids').value == array.array('q', [3, 4, 5])
    # Responses serialise as the real service types.
    data = typesupport.serialize(resp)
    assert typesupport.deserialize(data, SetParametersAtomically.Response).result.successful


def test_parameter_class_behaviour() -> None:
    assert Parameter.Type.from_parameter_value(True) == Parameter.Type.BOOL
    assert Parameter.Type.from_parameter_value([1, 2]) == Parameter.Type.INTEGER_ARRAY
    assert Parameter.Type.from_parameter_value([b'a']) == Parameter.Type.BYTE_ARRAY
    with pytest.raises(TypeError):
        Parameter.Type.from_parameter_value([1, 'a'])
    with pytest.raises(ValueError, match='do not agree'):
        Parameter('x', Parameter.Type.INTEGER, 1.0)
    msg = Parameter('b', value=[b'\x01', b'\xff']).to_parameter_msg()
    back = Parameter.from_parameter_msg(
        typesupport.deserialize(typesupport.serialize(msg), type(msg))
    )
    assert back.value == [b'\x01', b'\xff']
    assert Parameter.Type.DOUBLE.value == 3
    assert str(Parameter.Type.DOUBLE) == 'Type.DOUBLE'
