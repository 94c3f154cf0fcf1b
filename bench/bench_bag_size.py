"""Bag size and contents: file size, per-topic message counts read by the `mcap` library and
by rosbags' AnyReader, and per-topic bytes (serialized), for one or more recorded bags.

Usage: ``.venv/bin/python bench/bench_bag_size.py BAG [BAG ...]`` (bag folders, e.g. from
``needle run --bag DIR``). With two bags the second column set is compared to the first
(size ratio; counts per topic side by side). The counts of both readers must agree (the
script exits 1 when they do not).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mcap.reader import make_reader
from rich.console import Console
from rich.table import Table
from rosbags.highlevel import AnyReader


def read(bag: Path) -> dict:
    """Sizes, per-topic counts (both readers), bytes, and chunk compression of one bag."""
    files = sorted(bag.glob('*.mcap'))
    size = sum(f.stat().st_size for f in files)
    mcap_counts: dict[str, int] = {}
    payload: dict[str, int] = {}
    codecs: set[str] = set()
    for f in files:
        with f.open('rb') as stream:
            reader = make_reader(stream)
            codecs |= {c.compression or 'none' for c in reader.get_summary().chunk_indexes}
            for _s, channel, message in reader.iter_messages():
                mcap_counts[channel.topic] = mcap_counts.get(channel.topic, 0) + 1
                payload[channel.topic] = payload.get(channel.topic, 0) + len(message.data)
    with AnyReader([bag]) as reader:
        any_counts: dict[str, int] = {}
        for conn, _t, _raw in reader.messages():
            any_counts[conn.topic] = any_counts.get(conn.topic, 0) + 1
    return {
        'size': size,
        'mcap': mcap_counts,
        'anyreader': any_counts,
        'payload': payload,
        'codecs': codecs,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('bags', nargs='+', type=Path, help='bag folders')
    args = parser.parse_args(argv)
    console = Console()
    results = [read(b) for b in args.bags]
    ok = True
    table = Table(title='messages per topic (mcap library / rosbags AnyReader) and MB serialized')
    table.add_column('topic')
    for bag in args.bags:
        table.add_column(f'{bag.name}: count', justify='right')
        table.add_column('MB', justify='right')
    topics = sorted(set().union(*(r['mcap'] for r in results), *(r['anyreader'] for r in results)))
    for topic in topics:
        row = [topic]
        for r in results:
            a, b = r['mcap'].get(topic, 0), r['anyreader'].get(topic, 0)
            ok &= a == b
            row += [f'{a}' if a == b else f'{a} != {b}', f'{r["payload"].get(topic, 0) / 1e6:.1f}']
        table.add_row(*row)
    console.print(table)
    for bag, r in zip(args.bags, results, strict=True):
        console.print(
            f'{bag}: {r["size"] / 1e6:.1f} MB on disk, {sum(r["mcap"].values())} messages, '
            f'chunks {", ".join(sorted(r["codecs"]))}, '
            f'{sum(r["payload"].values()) / max(r["size"], 1):.2f}x serialized / on disk'
        )
    if len(results) > 1:
        console.print(
            f'size ratio {args.bags[1].name} / {args.bags[0].name}: '
            f'{results[1]["size"] / results[0]["size"]:.3f}'
        )
    if not ok:
        console.print('the two readers disagree on some counts', style='red')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
