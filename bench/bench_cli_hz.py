"""`ros2 topic hz` accuracy: the rate it reports for a 1 kHz publisher (target 1000 +/- 2 %).

A private router on a free loopback port, the ``cli_talker`` fixture publishing on absolute
deadlines at ``--rate`` Hz, and ``ros2 topic hz`` as a subprocess for ``--seconds`` s; prints
every reported average and the last one, and exits 1 when the last is outside the tolerance.

    .venv/bin/python bench/bench_cli_hz.py [--rate 1000] [--seconds 10]
"""

from __future__ import annotations

import argparse
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from _router import private_router  # bench/_router.py (the script folder is on sys.path)

ROOT = Path(__file__).resolve().parent.parent
TALKER = ROOT / 'tests' / 'rclpy_zenoh' / 'fixtures' / 'cli_talker.py'
TOLERANCE = 0.02
_RATE = re.compile(r'^average rate: ([0-9.]+)$')


def _ros2() -> list[str]:
    exe = Path(sys.executable).with_name('ros2')
    if exe.exists():
        return [str(exe)]
    found = shutil.which('ros2')
    return [found] if found else [sys.executable, '-m', 'rclpy_zenoh.ros2cli.main']


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def main() -> int:
    """Run the benchmark; exit 0 when the reported rate is within 2 %."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rate', type=float, default=1000.0, help='publisher rate, Hz')
    parser.add_argument('--seconds', type=float, default=10.0, help='how long hz runs, s')
    args = parser.parse_args()
    procs: list[subprocess.Popen] = []
    with private_router(ZENOH_ROUTER_CHECK_ATTEMPTS='-1', PYTHONUNBUFFERED='1') as env:
        return _measure(args, env, procs)


def _measure(args: argparse.Namespace, env: dict[str, str], procs: list) -> int:
    try:
        talker = subprocess.Popen(
            [sys.executable, str(TALKER), '--rate', str(args.rate)],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
        )  # fmt: skip
        procs.append(talker)
        if talker.stdout.readline().strip() != 'READY':
            raise RuntimeError('the talker fixture did not start')
        hz = subprocess.Popen(
            [*_ros2(), 'topic', 'hz', '/cli/chatter'],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        procs.append(hz)
        time.sleep(args.seconds)
        _stop(hz)
        out, err = hz.communicate(timeout=5)
        rates = [float(m.group(1)) for m in map(_RATE.match, out.splitlines()) if m]
        if not rates:
            print(f'ros2 topic hz reported nothing: {err.strip()}', file=sys.stderr)
            return 1
        last = rates[-1]
        print('reported averages:', ', '.join(f'{r:.3f}' for r in rates))
        error = last / args.rate - 1.0
        print(f'publisher {args.rate:.0f} Hz: ros2 topic hz reports {last:.3f} Hz '
              f'({error * 100:+.3f} %, window {args.seconds:.0f} s)')  # fmt: skip
        return 0 if abs(error) <= TOLERANCE else 1
    finally:
        for proc in reversed(procs):
            _stop(proc)


if __name__ == '__main__':
    sys.exit(main())
