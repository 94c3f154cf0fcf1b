"""rclpy_zenoh figures: round trip vs raw zenoh, image throughput, idle node memory.

Everything runs through a private router on a free loopback port and a private
ROS domain, in separate processes, so the figures include the middleware.

    .venv/bin/python bench/bench_rclpy_zenoh.py [--iterations N] [--seconds S]
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
from _router import private_router  # bench/_router.py (the script folder is on sys.path)

HERE = Path(__file__).parent
PROCS = HERE / 'procs'


def start(script: str, env, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, str(PROCS / script), *extra],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )


def stop(proc: subprocess.Popen) -> str:
    proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out or ''


def stats_us(samples_s: list[float]) -> tuple[float, float]:
    a = np.asarray(samples_s) * 1e6
    return float(np.median(a)), float(np.percentile(a, 99))


def rclpy_round_trip(env, iterations: int) -> list[float]:
    import rclpy
    from geometry_msgs.msg import PoseStamped

    echo = start('rclpy_echo.py', env)
    rclpy.init()
    node = rclpy.create_node('bench_rt')
    got = threading.Event()
    node.create_subscription(PoseStamped, '/bench/pong', lambda m: got.set(), 10)
    pub = node.create_publisher(PoseStamped, '/bench/ping', 10)
    msg = PoseStamped()
    msg.header.frame_id = 'tissue'
    times = []
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:  # until the echo answers
            got.clear()
            pub.publish(msg)
            rclpy.spin_once(node, timeout_sec=0.2)
            if got.is_set():
                break
        for i in range(iterations + 100):
            got.clear()
            t0 = time.perf_counter()
            pub.publish(msg)
            while not got.is_set():
                rclpy.spin_once(node, timeout_sec=1.0)
            if i >= 100:
                times.append(time.perf_counter() - t0)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        stop(echo)
    return times


def raw_round_trip(env, iterations: int, *, handoff: bool = False) -> list[float]:
    import zenoh

    from geometry_msgs.msg import PoseStamped
    from rclpy_zenoh import session as zsession
    from rclpy_zenoh.typesupport import serialize

    echo = start('raw_echo.py', env, *(['--handoff'] if handoff else []))
    echo.stdout.readline()
    s = zenoh.open(zsession.session_config())
    got = threading.Event()
    s.declare_subscriber('bench/pong', lambda sample: got.set())
    pub = s.declare_publisher('bench/ping')
    payload = serialize(PoseStamped())
    times = []
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            got.clear()
            pub.put(payload)
            if got.wait(0.2):
                break
        for i in range(iterations + 100):
            got.clear()
            t0 = time.perf_counter()
            pub.put(payload)
            got.wait(1.0)
            if i >= 100:
                times.append(time.perf_counter() - t0)
    finally:
        s.close()
        stop(echo)
    return times


def image_throughput(env, seconds: float, rate_hz: float | None) -> dict:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image

    sink = start('image_sink.py', env)
    rclpy.init()
    node = rclpy.create_node('bench_image_source')
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(Image, '/bench/image', qos)
    img = Image(height=256, width=256, encoding='mono8', step=256)
    img.data = np.random.default_rng(0).integers(0, 255, 256 * 256, dtype=np.uint8)
    try:
        deadline = time.monotonic() + 20
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)
        sent = 0
        t0 = time.perf_counter()
        period = 1.0 / rate_hz if rate_hz else 0.0
        while time.perf_counter() - t0 < seconds:
            img.header.frame_id = str(sent)
            pub.publish(img)
            sent += 1
            if period:
                target = t0 + sent * period
                while time.perf_counter() < target:
                    pass
        elapsed = time.perf_counter() - t0
        time.sleep(1.0)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    import json

    res = json.loads(stop(sink).strip().splitlines()[-1])
    return {'sent': sent, 'sent_rate_hz': sent / elapsed, **res}


def idle_rss_mib(env) -> float:
    proc = start('idle_node.py', env)
    proc.stdout.readline()
    time.sleep(2.0)
    rss_kib = 0
    for line in Path(f'/proc/{proc.pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            rss_kib = int(line.split()[1])
    stop(proc)
    return rss_kib / 1024


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--iterations', type=int, default=2000)
    ap.add_argument('--seconds', type=float, default=5.0)
    args = ap.parse_args()
    with private_router() as env:
        raw = raw_round_trip(env, args.iterations)
        raw_handoff = raw_round_trip(env, args.iterations, handoff=True)
        ours = rclpy_round_trip(env, args.iterations)
        rm, rp = stats_us(raw)
        hm, hp = stats_us(raw_handoff)
        om, op = stats_us(ours)
        print(f'round trip PoseStamped, raw zenoh:   median {rm:7.1f} us  p99 {rp:7.1f} us')
        print(
            f'  raw zenoh, echo hands off to its main thread: median {hm:7.1f} us  p99 {hp:7.1f} us'
        )
        print(f'round trip PoseStamped, rclpy_zenoh: median {om:7.1f} us  p99 {op:7.1f} us')
        print(
            f'  overhead ratio (ours / raw): median {om / rm:.2f}x  p99 {op / rp:.2f}x '
            f'(goal <= 1.5x)'
        )
        for rate in (200.0, 250.0, 500.0):
            r = image_throughput(env, args.seconds, rate)
            lost = r['sent'] - r['unique']
            label = f'{rate:.0f} Hz'
            print(
                f'Image 256x256 mono8, reliable, {label}: sent {r["sent"]} at '
                f'{r["sent_rate_hz"]:.0f} Hz, received {r["received"]} '
                f'({r["received"] / max(r["span_s"], 1e-9):.0f} Hz), lost {lost} '
                '(goal >= 200 Hz, 0 lost)'
            )
        print(f'idle node RSS: {idle_rss_mib(env):.1f} MiB')


if __name__ == '__main__':
    main()
