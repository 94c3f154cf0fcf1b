"""The graph table (needle_plant.topics): consistent in itself, the README's topic table, and
the QoS the nodes build from it."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from needle_plant import topics

README = Path(__file__).resolve().parents[2] / 'README.md'


def readme_rows() -> dict[str, tuple[str, str]]:
    """topic -> (type column, QoS kind named last in the rate column) of the README table."""
    text = README.read_text()
    section = text[text.index('## Topics (') : text.index('## Performance')]
    rows = {}
    for line in section.splitlines():
        match = re.match(r'^\| `(/[^`]+)` \| ([^|]+) \| [^|]+ \| (.+) \|$', line)
        if match:
            kind = match.group(3).rsplit(';', 1)[-1].strip()
            rows[match.group(1)] = (match.group(2).strip(), kind)
    return rows


def test_the_readme_lists_every_topic_of_the_graph_table_with_its_type_and_qos() -> None:
    rows = readme_rows()
    assert sorted(rows) == sorted(t.name for t in topics.TOPICS)
    for t in topics.TOPICS:
        readme_type, kind = rows[t.name]
        assert readme_type.split()[0] == t.type.replace('/msg/', '/'), t.name
        assert kind == t.qos, t.name


def test_the_table_is_consistent() -> None:
    assert len({t.name for t in topics.TOPICS}) == len(topics.TOPICS)
    for t in topics.TOPICS:
        assert t.qos in topics.QOS, t.name
        for node in (*t.publishers, *t.subscribers, *t.optional):
            assert node in topics.NODES, (t.name, node)
    # every node publishes something; the recorder is given every topic
    assert all(topics.published_by(n) for n in topics.NODES)
    assert set(topics.recorder_qos_overrides()) == {t.name for t in topics.TOPICS}
    with pytest.raises(KeyError):
        topics.by_name('/no/such/topic')


def test_qos_profiles_follow_the_table() -> None:
    from needle_plant.adapters_node import qos_profile
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

    pub, sub = qos_profile('tick', 'pub'), qos_profile('tick', 'sub')
    assert pub.history == HistoryPolicy.KEEP_ALL and pub.reliability == ReliabilityPolicy.RELIABLE
    assert sub.history == HistoryPolicy.KEEP_LAST and sub.depth == 50
    latched = qos_profile('latched', 'pub')
    assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL and latched.depth == 1
