"""A standalone Zenoh router for rclpy_zenoh graphs (the counterpart of ROS's ``rmw_zenohd``).

Run ``python -m rclpy_zenoh.router [--listen ENDPOINT ...]``. It listens on
``tcp/127.0.0.1:7447`` by default (loopback only; pass ``--listen tcp/0.0.0.0:7447`` to
accept other hosts), prints one line ``rclpy_zenoh router <zid> listening on <endpoints>`` on
stdout once it is open, and runs until SIGINT/SIGTERM.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from collections.abc import Sequence

import zenoh

from rclpy_zenoh.session import SessionConfigError, config_endpoints, router_config

__all__ = ['main', 'open_router']


def open_router(listen: Sequence[str] | None = None) -> zenoh.Session:
    """Open a router-mode session (router_config(listen)) and return it."""
    return zenoh.open(router_config(list(listen) if listen else None))


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point; returns the process exit status."""
    parser = argparse.ArgumentParser(
        prog='python -m rclpy_zenoh.router',
        description='Zenoh router for rclpy_zenoh / rmw_zenoh graphs (loopback by default).',
    )
    parser.add_argument(
        '--listen',
        action='append',
        metavar='ENDPOINT',
        help='endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable)',
    )
    args = parser.parse_args(argv)
    try:
        config = router_config(args.listen)
    except SessionConfigError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    endpoints = config_endpoints(config, 'listen/endpoints')
    try:
        session = zenoh.open(config)
    except Exception as err:  # zenoh.ZError: port in use, bad endpoint, ...
        print(f'error: cannot open the Zenoh router: {err}', file=sys.stderr)
        return 1
    stop = threading.Event()

    def _on_signal(signum: int, frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    print(f'rclpy_zenoh router {session.zid()} listening on {" ".join(endpoints)}', flush=True)
    try:
        while not stop.wait(0.5):
            pass
    finally:
        session.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
