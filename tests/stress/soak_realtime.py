#!/usr/bin/env python3
"""Soak: `needle run tests/stress/soak.yaml` (Fallahi case 1 slowed to 0.2 mm/s, realtime x1,
600 s simulated) with the memory of every process sampled every 5 s and the graph's lag
followed on /clock. Prints RSS growth per process after the first minute (goal < 5 %), the lag
drift (goal < 1 ms per minute), and whether the bag holds every tick and frame exactly once.

Usage: tests/stress/soak_realtime.py [--scenario PATH] (about 11 minutes; not run by pytest)
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from lockstep_under_load import ROUTER, check

NEEDLE = str(Path(sys.executable).with_name('needle'))
DOMAIN = 202


def graph_pids(domain: int) -> dict[int, str]:
    out = {}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / 'cmdline').read_bytes().split(b'\0')
            environ = (entry / 'environ').read_bytes()
        except OSError:
            continue
        if f'ROS_DOMAIN_ID={domain}'.encode() not in environ:
            continue
        if b'-m' in cmd:
            out[int(entry.name)] = cmd[cmd.index(b'-m') + 1].decode()
        elif b'record' in cmd:
            out[int(entry.name)] = 'recorder'
    return out


def rss_mib(pid: int) -> float | None:
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--scenario', default=str(Path(__file__).parent / 'soak.yaml'))
    args = parser.parse_args()
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        port = sock.getsockname()[1]
    os.environ['ZENOH_CONFIG_OVERRIDE'] = f'connect/endpoints=["tcp/127.0.0.1:{port}"]'
    os.environ['ROS_DOMAIN_ID'] = str(DOMAIN)
    os.environ['ZENOH_ROUTER_CHECK_ATTEMPTS'] = '-1'
    env = dict(os.environ)
    router_env = {k: v for k, v in env.items() if k != 'ZENOH_CONFIG_OVERRIDE'}
    router = subprocess.Popen(
        [*ROUTER, '--listen', f'tcp/127.0.0.1:{port}'], env=router_env, stdout=subprocess.DEVNULL
    )
    import rclpy
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    rclpy.init(args=[])
    node = Node('_soak_probe')
    clocks: list[tuple[float, float]] = []
    node.create_subscription(
        Clock,
        '/clock',
        lambda m: clocks.append((time.monotonic(), m.clock.sec + m.clock.nanosec * 1e-9)),
        100,
    )
    stop = threading.Event()
    threading.Thread(
        target=lambda: [rclpy.spin_once(node, timeout_sec=0.1) for _ in iter(stop.is_set, True)],
        daemon=True,
    ).start()
    memory: dict[str, list[tuple[float, float]]] = {}
    try:
        with tempfile.TemporaryDirectory() as tmp:
            bag = Path(tmp) / 'soak'
            run = subprocess.Popen(
                [NEEDLE, 'run', args.scenario, '--bag', str(bag), '--no-plots'],
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
            )
            # drained while it runs: a full pipe would block `needle run` in a print, and a
            # process that stops reading its Zenoh session stalls the reliable graph behind it
            lines: list[str] = []
            reader = threading.Thread(target=lambda: lines.extend(run.stdout), daemon=True)
            reader.start()
            t0 = time.monotonic()
            while run.poll() is None:
                for pid, name in graph_pids(DOMAIN).items():
                    rss = rss_mib(pid)
                    if rss is not None:
                        memory.setdefault(name, []).append((time.monotonic() - t0, rss))
                time.sleep(5.0)
            reader.join(timeout=30.0)
            output = ''.join(lines)
            problems = [f'exit {run.returncode}'] if run.returncode else check(bag)
    finally:
        stop.set()
        node.destroy_node()
        rclpy.try_shutdown()
        router.kill()
    print(output[-1500:])
    samples = [(w, s) for w, s in clocks if s > 0.001]  # after the pre-roll
    wall = np.array([w for w, _ in samples])
    sim = np.array([s for _, s in samples])
    lag = (wall - wall[0]) - (sim - sim[0])
    slope_ms_per_min = float(np.polyfit(wall - wall[0], lag, 1)[0]) * 1e3 * 60.0
    print(
        f'realtime: {sim[-1] - sim[0]:.1f} s simulated in {wall[-1] - wall[0]:.1f} s wall; '
        f'lag drift {slope_ms_per_min:+.3f} ms/min (goal < 1)'
    )
    worst = 0.0
    for name, series in sorted(memory.items()):
        after = [r for t, r in series if t >= 60.0]
        if len(after) < 2:
            continue
        growth = (after[-1] - after[0]) / after[0] * 100.0
        worst = max(worst, growth)
        print(f'{name:40s} RSS {after[0]:7.1f} -> {after[-1]:7.1f} MiB ({growth:+.1f} %)')
    print('lost messages: none' if not problems else 'PROBLEMS: ' + '; '.join(problems))
    ok = not problems and worst < 5.0 and abs(slope_ms_per_min) < 1.0
    print('soak: ' + ('ok' if ok else 'NOT MET'))
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
