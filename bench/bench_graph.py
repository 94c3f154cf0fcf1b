"""The node graph's speed and footprint: `.venv/bin/python bench/bench_graph.py`.

1. Lockstep (`needle run SCENARIO --rate max`, default fallahi_case1: 70 s simulated, 7000
   ticks of 10 ms, 1400 frames): real-time factor sim / wall after start-up, start-up time,
   CPU seconds and resident memory (now and peak) of every process, the graph's total; and the
   same scenario in process (`--in-process`) for the ratio graph / cores.
2. Realtime (`--rate realtime`, x1) for --realtime-s wall seconds: a probe node records
   (wall, sim) at every /clock message; the lag wall - sim is fitted with a line, and its slope
   (s of lag gained per s) says whether the graph keeps pace (0 = it does).

Figures only; never pass/fail.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _router import private_router

NEEDLE = str(Path(sys.executable).with_name('needle'))


def lockstep(scenario: str, workdir: Path, env: dict[str, str]) -> dict:
    bag = workdir / 'lockstep'
    out = workdir / 'lockstep.json'
    cmd = [NEEDLE, 'run', scenario, '--rate', 'max', '--bag', str(bag), '--json', str(out)]
    cmd.append('--no-plots')
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0:
        raise RuntimeError(f'needle run failed ({proc.returncode}):\n{proc.stdout[-3000:]}')
    return json.loads(out.read_text())


def in_process(scenario: str, workdir: Path) -> dict:
    out = workdir / 'inprocess.json'
    cmd = [NEEDLE, 'run', scenario, '--in-process', '--json', str(out)]
    subprocess.run(cmd, check=True, capture_output=True, timeout=1800)
    return json.loads(out.read_text())


def realtime(scenario: str, workdir: Path, env: dict[str, str], seconds: float) -> dict:
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    samples: list[tuple[float, float]] = []
    rclpy.init()
    node = Node('_bench_graph_probe')
    node.create_subscription(
        Clock,
        '/clock',
        lambda m: samples.append((time.monotonic(), m.clock.sec + m.clock.nanosec * 1e-9)),
        QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
    )
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            rclpy.spin_once(node, timeout_sec=0.1)

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    bag = workdir / 'realtime'
    cmd = [NEEDLE, 'run', scenario, '--rate', 'realtime', '--bag', str(bag), '--no-plots']
    cmd += ['--timeout', str(seconds), '--json', str(workdir / 'realtime.json')]
    subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=seconds + 600)
    stop.set()
    spinner.join(5.0)
    node.destroy_node()
    rclpy.try_shutdown()
    if len(samples) < 100:
        raise RuntimeError(f'only {len(samples)} /clock samples in the realtime run')
    wall = np.array([w for w, _ in samples])
    sim = np.array([s for _, s in samples])
    lag = (wall - wall[0]) - (sim - sim[0])
    slope = float(np.polyfit(wall - wall[0], lag, 1)[0])
    return {
        'wall_s': float(wall[-1] - wall[0]),
        'sim_s': float(sim[-1] - sim[0]),
        'lag_slope': slope,
        'lag_p99_ms': float(np.percentile(lag - lag.min(), 99) * 1e3),
        'lag_end_ms': float((lag[-1] - lag[0]) * 1e3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', default='fallahi_case1')
    parser.add_argument('--realtime-s', type=float, default=30.0, help='realtime run length')
    parser.add_argument('--skip-realtime', action='store_true')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp, private_router() as env:
        work = Path(tmp)
        data = lockstep(args.scenario, work, env)
        local = in_process(args.scenario, work)
        sim, wall, startup = data['sim_time_s'], data['wall_time_s'], data['startup_s']
        print(
            f'lockstep {args.scenario}: {sim:.2f} s simulated in {wall:.2f} s wall after a '
            f'{startup:.2f} s start-up: real-time factor {sim / wall:.2f} (goal >= 20)'
        )
        print(
            f'in process: {local["wall_time_s"]:.2f} s wall (real-time factor '
            f'{local["sim_time_s"] / local["wall_time_s"]:.1f}); graph / in-process wall '
            f'{wall / local["wall_time_s"]:.1f}x'
        )
        total_rss = 0.0
        print(f'{"process":<20} {"CPU s":>7} {"CPU %":>6} {"RSS MiB":>8} {"peak MiB":>9}')
        for name, u in data['processes'].items():
            total_rss += u['rss_mib']
            share = 100.0 * u['cpu_s'] / (startup + wall)
            print(
                f'{name:<20} {u["cpu_s"]:7.2f} {share:6.0f} {u["rss_mib"]:8.1f} '
                f'{u["peak_rss_mib"]:9.1f}'
            )
        print(f'graph total RSS {total_rss:.0f} MiB (goal < 1024; per node goal <= 150)')
        same = data['metrics'] == local['metrics']
        print(f'graph metrics == in-process metrics: {same}')
        if not args.skip_realtime:
            rt = realtime(args.scenario, work, env, args.realtime_s)
            print(
                f'realtime x1: {rt["sim_s"]:.2f} s simulated in {rt["wall_s"]:.2f} s wall; lag '
                f'slope {rt["lag_slope"] * 1e3:+.2f} ms/s, lag gained {rt["lag_end_ms"]:+.1f} ms, '
                f'p99 lag {rt["lag_p99_ms"]:.1f} ms'
            )


if __name__ == '__main__':
    main()
