"""The private router the middleware benchmarks share: a free loopback port, a private domain."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager

ROUTER_START_TIMEOUT_S = 10.0


def free_port() -> int:
    """A free loopback TCP port."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return int(s.getsockname()[1])


@contextmanager
def private_router(**extra_env: str) -> Iterator[dict[str, str]]:
    """Run `python -m rclpy_zenoh.router` on a free loopback port for the duration.

    Yields the environment for processes on it: ZENOH_CONFIG_OVERRIDE pointing at the router
    and a private ROS_DOMAIN_ID (both also applied to os.environ, so nodes created in the
    benchmark's own process join it), plus `extra_env` for the child processes.
    """
    port = free_port()
    endpoint = f'tcp/127.0.0.1:{port}'
    env = dict(os.environ)
    env['ZENOH_CONFIG_OVERRIDE'] = f'connect/endpoints=["{endpoint}"]'
    env['ROS_DOMAIN_ID'] = str(100 + port % 100)
    env.update(extra_env)
    proc = subprocess.Popen(
        [sys.executable, '-m', 'rclpy_zenoh.router', '--listen', endpoint],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + ROUTER_START_TIMEOUT_S
        while True:
            with socket.socket() as s:
                if s.connect_ex(('127.0.0.1', port)) == 0:
                    break
            if time.monotonic() > deadline or proc.poll() is not None:
                raise RuntimeError(f'the router on {endpoint} did not start')
            time.sleep(0.05)
        saved = {k: os.environ.get(k) for k in ('ZENOH_CONFIG_OVERRIDE', 'ROS_DOMAIN_ID')}
        os.environ.update({k: env[k] for k in saved})
        try:
            yield env
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
    finally:
        proc.terminate()
        proc.wait(10)
