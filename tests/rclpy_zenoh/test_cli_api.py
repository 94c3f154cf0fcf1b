"""Graph-free logic of the ``ros2`` verbs (rclpy_zenoh.ros2cli.api): no processes, no graph."""

from __future__ import annotations

import pytest

from rclpy_zenoh.ros2cli import api


def test_hidden_names():
    assert api.is_hidden_name('/_ros2cli_12')
    assert api.is_hidden_name('/a/_hidden/b')
    assert not api.is_hidden_name('/cli/chatter')
    assert api.fully_qualified('chatter') == '/chatter'


@pytest.mark.parametrize(
    ('text', 'label'),
    [
        ('1.5', 'Double value is: 1.5'),
        ('3', 'Integer value is: 3'),
        ('1e3', 'String value is: 1e3'),  # YAML 1.1: no dot, so a string
        ('1.0e3', 'String value is: 1.0e3'),  # YAML 1.1 wants a signed exponent
        ('1.0e+3', 'Double value is: 1000.0'),
        ('yes', 'Boolean value is: True'),
        ('off', 'Boolean value is: False'),
        ("'3'", 'String value is: 3'),
        ('[1, 2]', "Integer values are: array('q', [1, 2])"),
        ('[1.5, 2.5]', "Double values are: array('d', [1.5, 2.5])"),
        ('[a, b]', "String values are: ['a', 'b']"),
        ('[1, a]', 'String value is: [1, a]'),  # mixed list: the text as a string
    ],
)
def test_param_set_yaml11_typing_and_get_labels(text, label):
    value = api.python_value_to_parameter_value(text)
    assert api.format_parameter_value(value) == label


def test_param_not_set_and_dump_nesting():
    from rcl_interfaces.msg import ParameterValue

    with pytest.raises(api.CliInputError, match=r'^Parameter not set$'):
        api.format_parameter_value(ParameterValue())
    data = api.parameter_dump_dict('/n', [('b', 1), ('a.x', 2.0), ('a.y', 'z')])
    assert data == {'/n': {'ros__parameters': {'a': {'x': 2.0, 'y': 'z'}, 'b': 1}}}
    assert (
        api.dump_yaml(data)
        == '/n:\n  ros__parameters:\n    a:\n      x: 2.0\n      y: z\n    b: 1\n'
    )


def test_field_selection_truncation_and_csv():
    from sensor_msgs.msg import Image

    msg = Image(height=2, width=3, encoding='mono8')
    msg.header.frame_id = 'cam'
    msg.data = bytes(range(200))
    assert api.select_field(msg, 'header.frame_id') == 'cam'
    with pytest.raises(api.CliInputError, match=r"Invalid field value 'header\.nope'"):
        api.select_field(msg, 'header.nope')
    cut = api.truncate(list(range(200)), 128)
    assert len(cut) == 129 and cut[-1] == '...'
    assert api.truncate('x' * 130, 128) == 'x' * 128 + '...'
    assert len(api.truncate(list(range(200)), None)) == 200
    row = api.message_to_csv(msg, 5).split(',')
    assert row[:8] == ['0', '0', 'cam', '2', '3', 'mono8', '0', '0']
    assert row[8:] == ['0', '1', '2', '3', '4', '...']


def test_yaml_values_errors():
    assert api.parse_yaml_values('{data: hi}') == {'data': 'hi'}
    assert api.parse_yaml_values('') == {}
    with pytest.raises(api.CliInputError, match='YAML'):
        api.parse_yaml_values('{data: [')
    with pytest.raises(api.CliInputError, match='dictionary'):
        api.parse_yaml_values('- 1')


def test_hz_statistics_and_format():
    stats = api.HzStats(window_size=3)
    assert stats.report() is None
    for t_ns in (0, 10_000_000, 20_000_000, 30_000_000, 50_000_000):
        stats.add(t_ns)
    rate, min_s, max_s, std_s, window = stats.compute()
    # Window of 3 intervals (10, 10, 20 ms): mean 13.333 ms.
    assert rate == pytest.approx(75.0)
    assert (min_s, max_s, window) == (0.01, 0.02, 4)
    assert std_s == pytest.approx(0.0047140, rel=1e-4)
    assert stats.report() == (
        'average rate: 75.000\n\tmin: 0.010s max: 0.020s std dev: 0.00471s window: 4'
    )
    assert stats.report() is None  # nothing new since the last report
    with pytest.raises(api.CliInputError):
        api.HzStats(0)


def test_qos_adapts_to_publishers():
    reliable_tl = {'reliability': 1, 'durability': 1}
    best_effort_volatile = {'reliability': 2, 'durability': 2}
    assert api.adapt_qos([]) == (1, 2)
    assert api.adapt_qos([reliable_tl]) == (1, 1)
    assert api.adapt_qos([reliable_tl, best_effort_volatile]) == (2, 2)


def test_layouts():
    entries = [('/a', ['std_msgs/msg/String']), ('/b', ['x/msg/Y'])]
    assert api.names_and_types_lines(entries, True) == '/a [std_msgs/msg/String]\n/b [x/msg/Y]'
    assert api.node_info_section(entries[:1]) == '    /a: std_msgs/msg/String'
