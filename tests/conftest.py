"""Fixtures of every test directory: a private Zenoh router and a private ROS env.

The one conftest of the test tree (pytest runs with --import-mode=importlib; the tree has no
packages). Each test directory keeps its helper scripts in its own ``fixtures/`` folder.

- ``zenoh_router`` (session scope): ``python -m rclpy_zenoh.router`` on a free loopback port;
  yields a :class:`RouterInfo` (``endpoint``, ``port``, ``process``).
- ``ros_env`` (function scope): a full environment dict (a copy of ``os.environ``) with
  ``ZENOH_CONFIG_OVERRIDE`` pointing node sessions at that router, a ROS_DOMAIN_ID unique
  within the test run, and ``ZENOH_ROUTER_CHECK_ATTEMPTS=-1`` (the router is known to run, so
  no process embeds one of its own). Also applied to ``os.environ`` for in-process use; pass
  it as ``env=`` to subprocesses.
- ``spawn``: start a process (e.g. a ``fixture_script``) that is killed and reaped at
  teardown, whatever the test's outcome.
- ``fixture_script(name)``: absolute path of a script in the ``fixtures/`` folder beside the
  requesting test module.
- ``read_line(proc, timeout_s=10.0)``: the next stdout line of a ``spawn``-ed process
  (stripped), failing the test on timeout or EOF.
- ``graph_env(domain)`` (session scope): the environment of a node graph on the private router in
  ROS domain ``domain`` (for `needle run` and node processes; module fixtures may use it).
- ``graph_pids(word, env)``: PIDs of the processes with ``word`` in their command line that run
  with ``env``'s ROS domain and Zenoh endpoint (another suite's graph on the machine never
  matches).
- ``ros2(env, *args, timeout=60.0)``: run the ``ros2`` CLI (bounded), output captured as text;
  ``ros2.command`` is the argv prefix, for CLI verbs a test ``spawn``-s (echo, hz).
"""

from __future__ import annotations

import contextlib
import itertools
import os
import queue
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

ROUTER_START_TIMEOUT_S = 15.0
PROCESS_KILL_TIMEOUT_S = 5.0
WAIT_LINE_S = 10.0
CLI_TIMEOUT_S = 60.0

# Domain ids unique within one pytest run; runs do not share routers, so runs cannot clash.
_domain_ids = itertools.count(1)


@dataclass(frozen=True)
class RouterInfo:
    """The private router of this test session."""

    endpoint: str
    port: int
    process: subprocess.Popen


def _free_loopback_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return int(sock.getsockname()[1])


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
    with contextlib.suppress(subprocess.TimeoutExpired):  # a process stuck in the kernel
        proc.wait(timeout=PROCESS_KILL_TIMEOUT_S)
    for stream in (proc.stdout, proc.stderr, proc.stdin):
        if stream is not None:
            stream.close()


def _clean_env() -> dict[str, str]:
    env = dict(os.environ)
    for name in ('ZENOH_SESSION_CONFIG_URI', 'ZENOH_ROUTER_CONFIG_URI', 'ZENOH_CONFIG_OVERRIDE'):
        env.pop(name, None)
    env['PYTHONUNBUFFERED'] = '1'
    return env


@pytest.fixture(scope='session')
def zenoh_router() -> Iterator[RouterInfo]:
    """Start a private router on a free loopback port; kill it at the end of the session."""
    from rclpy_zenoh.session import router_answers

    last_error = ''
    for _ in range(3):  # the free port may be taken between probe and bind
        port = _free_loopback_port()
        endpoint = f'tcp/127.0.0.1:{port}'
        proc = subprocess.Popen(
            [sys.executable, '-m', 'rclpy_zenoh.router', '--listen', endpoint],
            env=_clean_env(),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        deadline = time.monotonic() + ROUTER_START_TIMEOUT_S
        while proc.poll() is None and time.monotonic() < deadline:
            if router_answers(0.5, connect=endpoint):
                break
        else:
            if proc.poll() is None:
                last_error = f'no answer on {endpoint} within {ROUTER_START_TIMEOUT_S} s'
                _stop(proc)
            else:
                _, err = proc.communicate(timeout=PROCESS_KILL_TIMEOUT_S)
                last_error = err.decode(errors='replace')
            continue
        try:
            yield RouterInfo(endpoint=endpoint, port=port, process=proc)
        finally:
            _stop(proc)
        return
    pytest.fail(f'the private Zenoh router did not start: {last_error}')


@pytest.fixture
def ros_env(zenoh_router: RouterInfo, monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """Environment for nodes on the private router and a private ROS_DOMAIN_ID."""
    env = _clean_env()
    env['ZENOH_CONFIG_OVERRIDE'] = f'connect/endpoints=["{zenoh_router.endpoint}"]'
    env['ROS_DOMAIN_ID'] = str(next(_domain_ids) % 232 + 1)
    env['ZENOH_ROUTER_CHECK_ATTEMPTS'] = '-1'
    for name in ('ZENOH_SESSION_CONFIG_URI', 'ZENOH_ROUTER_CONFIG_URI'):
        monkeypatch.delenv(name, raising=False)
    for name in ('ZENOH_CONFIG_OVERRIDE', 'ROS_DOMAIN_ID', 'ZENOH_ROUTER_CHECK_ATTEMPTS'):
        monkeypatch.setenv(name, env[name])
    return env


@pytest.fixture
def fixture_script(request: pytest.FixtureRequest) -> Callable[[str], str]:
    """Return a function mapping a script name to its path in the test module's fixtures/."""
    fixtures_dir = Path(request.path).resolve().parent / 'fixtures'

    def _path(name: str) -> str:
        path = fixtures_dir / name
        if not path.is_file():
            raise FileNotFoundError(f'no fixture script {name!r} in {fixtures_dir}')
        return str(path)

    return _path


@pytest.fixture
def spawn() -> Iterator[Callable[..., subprocess.Popen]]:
    """Start processes that are killed (SIGKILL) and reaped at teardown.

    ``spawn(args, env=..., **popen_kwargs)``; stdout/stderr default to pipes (text mode).
    A first element ending in ``.py`` is run with this interpreter.
    """
    procs: list[subprocess.Popen] = []

    def _spawn(
        args: Sequence[str], env: dict[str, str] | None = None, **kwargs
    ) -> subprocess.Popen:
        argv = list(args)
        if argv and argv[0].endswith('.py'):
            argv.insert(0, sys.executable)
        kwargs.setdefault('stdout', subprocess.PIPE)
        kwargs.setdefault('stderr', subprocess.PIPE)
        kwargs.setdefault('text', True)
        proc = subprocess.Popen(argv, env=env, **kwargs)
        procs.append(proc)
        return proc

    try:
        yield _spawn
    finally:
        for proc in procs:
            _stop(proc)


@pytest.fixture
def read_line() -> Callable[..., str]:
    """Return ``read_line(proc, timeout_s=10.0) -> str`` (stdout of a text-mode process)."""

    def _read(proc: subprocess.Popen, timeout_s: float = 10.0) -> str:
        lines: queue.Queue[str] = queue.Queue()
        threading.Thread(target=lambda: lines.put(proc.stdout.readline()), daemon=True).start()
        try:
            line = lines.get(timeout=timeout_s)
        except queue.Empty:
            pytest.fail(f'no output line from {proc.args} within {timeout_s} s')
        if not line:
            err = proc.stderr.read() if proc.stderr and proc.poll() is not None else ''
            pytest.fail(f'{proc.args} closed stdout (exit {proc.poll()}): {err}')
        return line.strip()

    return _read


@pytest.fixture
def wait_line() -> Callable[..., str]:
    """Return ``wait_line(proc, prefix, timeout=10.0)``: the first stdout line with that prefix."""

    def wait_line(proc: subprocess.Popen, prefix: str, timeout: float = WAIT_LINE_S) -> str:
        """The first stdout line of `proc` starting with `prefix` (fails on timeout or exit)."""
        lines = getattr(proc, 'lines_queue', None)
        if lines is None:
            lines = proc.lines_queue = queue.Queue()

            def pump() -> None:
                for line in proc.stdout:
                    lines.put(line)
                lines.put(None)

            threading.Thread(target=pump, daemon=True).start()
        deadline = time.monotonic() + timeout
        while (remaining := deadline - time.monotonic()) > 0:
            try:
                line = lines.get(timeout=remaining)
            except queue.Empty:
                break
            if line is None:
                lines.put(None)
                break
            if line.startswith(prefix):
                return line.strip()
        pytest.fail(f'no {prefix!r} line from {proc.args} (exit code {proc.poll()})')

    return wait_line


@pytest.fixture
def ctx(ros_env: dict[str, str]) -> Iterator[Any]:
    """An initialised private context, shut down afterwards."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, args=[])
    yield context
    context.try_shutdown()


def ros2_command() -> list[str]:
    """The argv prefix of the ``ros2`` CLI: this venv's console script, else the one on PATH
    (a sourced ROS 2), else the drop-in's module."""
    exe = Path(sys.executable).with_name('ros2')
    if exe.exists():
        return [str(exe)]
    found = shutil.which('ros2')
    return [found] if found else [sys.executable, '-m', 'rclpy_zenoh.ros2cli.main']


class Ros2Cli:
    """``ros2(env, *args, timeout=...)``: one bounded run of the ``ros2`` CLI."""

    def __init__(self) -> None:
        self.command = ros2_command()

    def __call__(
        self, env: dict[str, str], *args: str, timeout: float = CLI_TIMEOUT_S
    ) -> subprocess.CompletedProcess:
        return subprocess.run(
            [*self.command, *args], env=env, capture_output=True, text=True, timeout=timeout
        )


@pytest.fixture
def ros2() -> Ros2Cli:
    """Return the ``ros2`` CLI runner (see :class:`Ros2Cli`)."""
    return Ros2Cli()


@pytest.fixture(scope='session')
def graph_env(zenoh_router: RouterInfo) -> Iterator[Callable[[int], dict[str, str]]]:
    """Return ``graph_env(domain)``: a graph's environment on the private router.

    At the end of the session, processes still running with one of these environments (the
    nodes of a `needle run` a failed test killed; they run in sessions of their own) are
    killed, so they cannot outlive the suite.
    """
    made: list[dict[str, str]] = []

    def make(domain: int) -> dict[str, str]:
        env = _clean_env()
        env['ZENOH_CONFIG_OVERRIDE'] = f'connect/endpoints=["{zenoh_router.endpoint}"]'
        env['ROS_DOMAIN_ID'] = str(domain)
        env['ZENOH_ROUTER_CHECK_ATTEMPTS'] = '-1'
        made.append(env)
        return env

    yield make
    for env in made:
        for pid in graph_processes(None, env):
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)


def graph_processes(word: str | None, env: dict[str, str]) -> list[int]:
    """PIDs of this machine's processes (not this one) with `word` as an argument of their
    command line (any, for None) whose environment has `env`'s ROS_DOMAIN_ID and
    ZENOH_CONFIG_OVERRIDE (Linux /proc)."""
    wanted = [
        f'{name}={env[name]}'.encode()
        for name in ('ROS_DOMAIN_ID', 'ZENOH_CONFIG_OVERRIDE')
        if name in env
    ]
    pids = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            cmd = (entry / 'cmdline').read_bytes().split(b'\0')
            environ = (entry / 'environ').read_bytes().split(b'\0')
        except OSError:
            continue
        if (word is None or word.encode() in cmd) and all(item in environ for item in wanted):
            pids.append(int(entry.name))
    return pids


@pytest.fixture(scope='session')
def graph_pids() -> Callable[[str | None, dict[str, str]], list[int]]:
    """Return :func:`graph_processes`."""
    return graph_processes
