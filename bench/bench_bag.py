"""Bag recorder figures: no loss at 256x256 mono8 20 Hz + four 1 kHz topics, CPU, RSS.

Throughput run: a publisher process sends 256x256 mono8 images at 20 Hz and four 1 kHz
std_msgs/Int64 topics for --duration-s seconds (default 60) to `ros2 bag record`; published
count must equal recorded count per topic (read back with the mcap library); the recorder's CPU
share comes from /proc/<pid>/stat (utime + stime over wall time, 100 % = one core).
Memory run: the recorder records the 20 Hz image stream alone for --rss-duration-s seconds
(default 600) and its RSS (VmRSS) is reported at --rss-early-s (default 60) and at the end.

    .venv/bin/python bench/bench_bag.py [--duration-s 60] [--rss-duration-s 600] [--json F]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _router import private_router  # bench/_router.py (the script folder is on sys.path)

ROS2 = shutil.which('ros2') or str(Path(sys.executable).parent / 'ros2')
IMAGE_TOPIC = '/bench/image'
FAST_TOPICS = [f'/bench/fast{i}' for i in range(4)]
IMAGE_HZ = 20.0
FAST_HZ = 1000.0
CLK_TCK = os.sysconf('SC_CLK_TCK')


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process (s), from /proc/<pid>/stat."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def rss_mib(pid: int) -> float:
    """Resident set size (MiB) from /proc/<pid>/status."""
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024
    return float('nan')


# --- publisher process ----------------------------------------------------------------------


def publish(duration_s: float, with_fast: bool) -> None:
    """Publisher mode: wait for the recorder, publish on a fixed schedule, print counts (JSON)."""
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import Image
    from std_msgs.msg import Int64

    rclpy.init(args=[])
    node = Node('bench_bag_publisher')
    qos = QoSProfile(depth=1000)
    image_pub = node.create_publisher(Image, IMAGE_TOPIC, qos)
    fast = [node.create_publisher(Int64, t, qos) for t in FAST_TOPICS] if with_fast else []
    topics = [IMAGE_TOPIC] + (FAST_TOPICS if with_fast else [])
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not all(node.count_subscribers(t) for t in topics):
        time.sleep(0.05)
    time.sleep(0.5)
    image = Image(height=256, width=256, encoding='mono8', step=256)
    image_bytes = [bytes([k]) * (256 * 256) for k in range(4)]
    n_image = int(duration_s * IMAGE_HZ)
    n_fast = int(duration_s * FAST_HZ) if with_fast else 0
    counts = dict.fromkeys(topics, 0)
    msg = Int64()
    start = time.perf_counter()
    tick_s = 1.0 / FAST_HZ
    i_fast = i_image = 0
    while i_fast < n_fast or i_image < n_image:
        now = time.perf_counter() - start
        while i_fast < n_fast and i_fast * tick_s <= now:
            msg.data = i_fast
            for pub in fast:
                pub.publish(msg)
            i_fast += 1
        if i_image < n_image and i_image / IMAGE_HZ <= now:
            image.header.frame_id = str(i_image)
            image.data = image_bytes[i_image % 4]
            image_pub.publish(image)
            i_image += 1
        if i_fast >= n_fast and i_image >= n_image:
            break
        next_due = min(
            i_fast * tick_s if i_fast < n_fast else 1e18,
            i_image / IMAGE_HZ if i_image < n_image else 1e18,
        )
        sleep = next_due - (time.perf_counter() - start)
        if sleep > 0.0002:
            time.sleep(sleep - 0.0001)
    counts[IMAGE_TOPIC] = i_image
    for t in FAST_TOPICS if with_fast else []:
        counts[t] = i_fast
    elapsed = time.perf_counter() - start
    print(json.dumps({'published': counts, 'elapsed_s': elapsed}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


# --- runs ------------------------------------------------------------------------------------


def recorded_counts(bag: Path) -> dict[str, int]:
    """Messages per topic, from the MCAP summary (mcap library)."""
    from mcap.reader import make_reader

    with next(bag.glob('*.mcap')).open('rb') as stream:
        summary = make_reader(stream).get_summary()
    return {
        c.topic: summary.statistics.channel_message_counts.get(cid, 0)
        for cid, c in summary.channels.items()
    }


def run(
    env: dict, workdir: Path, name: str, duration_s: float, with_fast: bool, rss_at: list[float]
) -> dict:
    """One recording: recorder + publisher; returns counts, CPU share and RSS samples."""
    topics = [IMAGE_TOPIC] + (FAST_TOPICS if with_fast else [])
    bag = workdir / name
    rec = subprocess.Popen(
        [ROS2, 'bag', 'record', '-o', str(bag), '--topics', *topics],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    pub = subprocess.Popen(
        [sys.executable, __file__, '--publish', str(duration_s)]
        + (['--with-fast'] if with_fast else []),
        env=env,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        # Wait until publishing starts (the publisher waits for the recorder's subscriptions).
        time.sleep(1.0)
        cpu0, wall0 = cpu_seconds(rec.pid), time.monotonic()
        rss = []
        pending = sorted(rss_at)
        while pub.poll() is None:
            elapsed = time.monotonic() - wall0
            if pending and elapsed >= pending[0]:
                rss.append({'at_s': round(elapsed, 1), 'rss_mib': round(rss_mib(rec.pid), 1)})
                pending.pop(0)
            time.sleep(0.2)
        rss.append(
            {'at_s': round(time.monotonic() - wall0, 1), 'rss_mib': round(rss_mib(rec.pid), 1)}
        )
        cpu1, wall1 = cpu_seconds(rec.pid), time.monotonic()
        result = json.loads(pub.stdout.read().strip().splitlines()[-1])
        time.sleep(1.0)  # last samples in flight
        rec.send_signal(signal.SIGINT)
        rc = rec.wait(timeout=60)
    finally:  # never leave a recorder or publisher behind
        for proc in (pub, rec):
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)
    recorded = recorded_counts(bag)
    published = result['published']
    return {
        'duration_s': duration_s,
        'publisher_elapsed_s': round(result['elapsed_s'], 2),
        'published': published,
        'recorded': {t: recorded.get(t, 0) for t in published},
        'lossless': all(recorded.get(t, 0) == n for t, n in published.items()),
        'recorder_cpu_percent_of_one_core': round(100 * (cpu1 - cpu0) / (wall1 - wall0), 1),
        'recorder_rss': rss,
        'recorder_exit_code': rc,
        'bag_mib': round(sum(p.stat().st_size for p in bag.iterdir()) / 2**20, 1),
    }


def main() -> None:
    """Command line."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--duration-s', type=float, default=60.0, help='throughput run length')
    parser.add_argument('--rss-duration-s', type=float, default=600.0, help='memory run length')
    parser.add_argument('--rss-early-s', type=float, default=60.0, help='first RSS sample')
    parser.add_argument('--skip-throughput', action='store_true')
    parser.add_argument('--skip-rss', action='store_true')
    parser.add_argument('--json', type=Path, help='write the figures here too')
    parser.add_argument('--publish', type=float, help=argparse.SUPPRESS)
    parser.add_argument('--with-fast', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.publish is not None:
        publish(args.publish, args.with_fast)
        return
    figures: dict = {}
    with (
        private_router(ZENOH_ROUTER_CHECK_ATTEMPTS='-1', PYTHONUNBUFFERED='1') as env,
        tempfile.TemporaryDirectory(prefix='bench_bag_') as tmp,
    ):
        if not args.skip_throughput:
            figures['throughput'] = run(env, Path(tmp), 'mixed', args.duration_s, True, [])
            print(json.dumps({'throughput': figures['throughput']}, indent=2), flush=True)
        if not args.skip_rss:
            figures['memory'] = run(
                env, Path(tmp), 'images', args.rss_duration_s, False, [args.rss_early_s]
            )
            print(json.dumps({'memory': figures['memory']}, indent=2), flush=True)
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))


if __name__ == '__main__':
    main()
