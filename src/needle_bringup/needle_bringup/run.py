"""`needle run [SCENARIO]`: the node graph of a scenario, each node its own process, recorded.

Order of events:
1. load the scenario, apply --seed / --rate, validate every node's parameters and the
   cross-node rules; on any error print it and exit 2 before anything starts;
2. start a Zenoh router if none answers on the configured endpoint (the drop-in runtime only;
   ZENOH_CONFIG_OVERRIDE / ROS_DOMAIN_ID are honoured through the environment);
3. `ros2 bag record -s mcap -a --use-sim-time --storage-config-file F -o BAG` (zstd chunk
   compression, `--bag-compression`); once it has created BAG, the report folder
   (params.yaml, scenario.yaml, logs/) is moved to BAG/report/;
4. every node of the scenario as `python -m <package>.<node> --ros-args --params-file
   <a copy of BAG/report/params.yaml> -p use_sim_time:=true`, output to
   BAG/report/logs/<node>.log; the plant is told autostart: false;
5. a hidden in-process node `_needle_run` waits until every node is in the graph, the
   recorder subscribes to every topic they publish and /needle_plant/start is offered, then
   calls it, and watches ground truth, commands and the controller state for the end rule;
6. orderly shutdown with SIGINT (plant, controller, tracker, imager, planner, recorder last),
   exit codes checked; then the bag is analysed (metrics table, plots, run.json).

Exit status: 0 done, 2 bad scenario or arguments, 3 a process died or failed to start or stop
cleanly, 4 the wall-clock --timeout ended the run, 130 interrupted (Ctrl-C). In every case
the recorder is stopped with SIGINT, so the bag is complete and readable.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import shutil
import signal
import struct
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Protocol

import numpy as np
import yaml
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from needle_bringup.analysis import REPORT_DIR, SCENARIO_FILE
from needle_bringup.argtypes import positive_number
from needle_bringup.errors import NeedleBringupError
from needle_bringup.foxglove import live as live_view
from needle_bringup.procfs import process_state, process_usage, socket_queues
from needle_bringup.recorder import record_arguments
from needle_bringup.scenario import (
    DEFAULT_SCENARIO,
    NODE_MODULES,
    Scenario,
    ScenarioError,
    load_scenario,
    parse_rate,
)
from needle_plant import codecs, topics
from needle_plant.run_node import stop_signals_blocked
from needle_plant.ticks import TickError, period_ns, tick_index

__all__ = [
    'EXIT_DIED',
    'EXIT_INTERRUPTED',
    'EXIT_OK',
    'EXIT_TIMEOUT',
    'EXIT_USAGE',
    'RunError',
    'add_arguments',
    'default_bag_dir',
    'run',
]

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_DIED = 3
EXIT_TIMEOUT = 4
EXIT_INTERRUPTED = 130

RUN_NODE_NAME = '_needle_run'
RECORDER_NODE_NAME = 'rosbag2_recorder'
START_SERVICE = '/needle_plant/start'
#: nodes are stopped in this order, the recorder after all of them
SHUTDOWN_ORDER = topics.NODES
# What each node must have declared before the plant may start (the graph table,
# needle_plant.topics). A node appears in the graph before its publishers and subscriptions,
# so its presence is not enough.
EXPECTED_PUBLISHES: dict[str, tuple[str, ...]] = {n: topics.published_by(n) for n in topics.NODES}
EXPECTED_SUBSCRIBES: dict[str, tuple[str, ...]] = {n: topics.subscribed_by(n) for n in topics.NODES}
STARTUP_TIMEOUT_S = 120.0  # 2 shared cores: five interpreters importing numpy/scipy/OpenCV
ROUTER_TIMEOUT_S = 15.0
BAG_CREATE_TIMEOUT_S = 30.0
START_CALL_TIMEOUT_S = 10.0
STOP_TIMEOUT_S = 10.0
KILL_TIMEOUT_S = 5.0
# Before its SIGINT the recorder gets this long to resume (if stopped) and read what its sockets
# and the router's end of them still hold; the queues must stay empty this many polls.
RECORDER_DRAIN_TIMEOUT_S = 60.0
RECORDER_DRAIN_QUIET_POLLS = 3
LOG_TAIL_LINES = 15
DEATH_MARGIN_S = 1.0
STALL_S = 15.0  # lockstep: no new tick for this long (wall) ends the run as a failure
RECORDER_NAME = 'recorder'  # process names in logs and reports
RECORDER_QOS_FILE = 'recorder_qos.yaml'  # in the report: the QoS the recorder subscribed with
RECORDER_STORAGE_FILE = 'recorder_mcap.yaml'  # in the report: the MCAP writer options
#: --bag-compression choices -> rosbag2 MCAP storage config (libmcap McapWriterOptions keys).
#: zstd at libmcap's Default level (1) by default: the speckled ultrasound frames compress to
#: 0.83 there and not at all at 'fastest' (-5, rosbag2's zstd_fast), and 'slowest' (19,
#: zstd_small) costs ~25 ms per frame in the recorder for 0.75 (measured on 256 x 256 frames).
BAG_COMPRESSION = {
    'none': {'compression': 'None'},
    **{
        level.lower(): {'compression': 'Zstd', 'compressionLevel': level}
        for level in ('Fastest', 'Fast', 'Default', 'Slow', 'Slowest')
    },
}
ROUTER_NAME = 'router'
_POLL_S = 0.05


class RunError(NeedleBringupError, RuntimeError):
    """The run could not be carried out (a process died, startup timed out, ...)."""

    def __init__(self, message: str, exit_code: int = EXIT_DIED) -> None:
        super().__init__(message)
        self.exit_code = exit_code


class _InterruptedError(Exception):
    """Ctrl-C arrived: stop everything in order."""


# --------------------------------------------------------------------------------- arguments


def rate_arg(text: str) -> tuple[str, float | None]:
    """argparse type of --rate: 'max', 'realtime' or a number N > 0."""
    try:
        return parse_rate(text)
    except ScenarioError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


_positive_seconds = positive_number('seconds', 'must be > 0 s')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from needle_bringup.studies.common import seed_int

    parser.add_argument(
        'scenario',
        nargs='?',
        default=DEFAULT_SCENARIO,
        help=f'scenario name (see `needle scenarios`) or path of a scenario .yaml '
        f'(default {DEFAULT_SCENARIO})',
    )
    parser.add_argument(
        '--rate',
        type=rate_arg,
        default=None,
        metavar='max|realtime|N',
        help="pacing: 'max' = lockstep, as fast as the graph allows, deterministic; "
        "'realtime' = the plant follows the wall clock and never waits; N = realtime at N x "
        "(default: the scenario's, usually max)",
    )
    parser.add_argument(
        '--seed', type=seed_int, default=None, help="seed of every node (default: the scenario's)"
    )
    parser.add_argument(
        '--realism',
        choices=('ideal', 'lab'),
        default=None,
        help="disturbance models: 'ideal' (the papers' models) or 'lab' (the set-up's, "
        "docs/realism.md), as node parameters (default: the scenario's, usually ideal)",
    )
    parser.add_argument(
        '--bag',
        type=Path,
        metavar='DIR',
        default=None,
        help='bag folder to create (must not exist; default bags/<scenario>_<YYYYmmdd-HHMMSS>); '
        'the report (params, logs, plots, run.json) goes into DIR/report/',
    )
    parser.add_argument('--json', type=Path, metavar='FILE', help='also write run.json here')
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    parser.add_argument(
        '--in-process',
        action='store_true',
        help="no middleware: call the nodes' cores in one process in the lockstep order "
        '(the same trajectory as a --rate max graph run; no bag, no plots)',
    )
    parser.add_argument(
        '--bag-compression',
        choices=list(BAG_COMPRESSION),
        default='default',
        help="zstd level of the bag's MCAP chunks, libmcap's names (rosbag2's zstd_fast preset "
        "is 'fastest', zstd_small 'slowest'); 'none' writes uncompressed chunks (default: "
        '%(default)s, zstd level 1)',
    )
    parser.add_argument(
        '--timeout',
        type=_positive_seconds,
        default=None,
        metavar='S',
        help='wall-clock limit of the insertion in seconds (exit 4 when it ends the run)',
    )
    live_view.add_arguments(parser)  # --foxglove [PORT], --foxglove-host, --no-scene


def default_bag_dir(scenario: str, now: float | None = None) -> Path:
    """bags/<scenario>_<YYYYmmdd-HHMMSS> (local time)."""
    stamp = time.strftime('%Y%m%d-%H%M%S', time.localtime(now))
    return Path('bags') / f'{scenario}_{stamp}'


# --------------------------------------------------------------------------------- processes


@dataclass
class _Proc:
    name: str
    popen: subprocess.Popen
    log_path: Path
    log: IO[bytes]
    exit_code: int | None = None
    reported: bool = False

    def poll(self) -> int | None:
        if self.exit_code is None:
            self.exit_code = self.popen.poll()
        return self.exit_code


def _tail(path: Path, n: int = LOG_TAIL_LINES) -> str:
    try:
        lines = path.read_text('utf8', errors='replace').splitlines()
    except OSError:
        return '(no log)'
    return '\n'.join(lines[-n:]) if lines else '(empty log)'


def _ros2_command() -> list[str]:
    """The repo's ros2 CLI: the script next to this interpreter, else PATH, else the module."""
    beside = Path(sys.executable).with_name('ros2')
    if beside.is_file():
        return [str(beside)]
    found = shutil.which('ros2')
    if found:
        return [found]
    from needle_bringup.watcher_node import ROS2CLI_MODULE

    return [sys.executable, '-m', ROS2CLI_MODULE]


def _child_env() -> dict[str, str]:
    env = dict(os.environ)
    env['PYTHONUNBUFFERED'] = '1'
    return env


@dataclass
class _RunState:
    """What the watcher node has seen (written by callbacks, read by the main loop)."""

    first_tick_wall: float | None = None
    truth: dict[int, float] = field(default_factory=dict)  # stamp ns -> tip depth z [m]
    last_truth_ns: int = -1
    last_depth_m: float = 0.0
    commands: set[int] = field(default_factory=set)
    done_ns: int | None = None
    depth_end_ns: int | None = None  # first tick at the end depth whose command was seen
    time_end_ns: int | None = None  # first tick at the time limit whose command was seen
    limit_end_ns: int | None = None  # first tick at the plant's safety depth limit
    last_truth_wall: float | None = None  # monotonic time of the newest tick seen


class _GraphProbe(Protocol):
    """What the readiness check reads: an Orchestrator, or launch_start.py's stand-in."""

    @property
    def _node(self) -> Any: ...  # the rclpy node that sees the graph
    @property
    def scenario(self) -> Scenario: ...
    @property
    def validated(self) -> dict[str, dict[str, Any]]: ...
    def _expected_subscriptions(self, name: str) -> tuple[str, ...]: ...


class Orchestrator:
    """Starts, watches and stops the processes of one run."""

    def __init__(
        self,
        scenario: Scenario,
        bag: Path,
        console: Console,
        *,
        timeout_s: float | None = None,
        bag_compression: str = 'default',
    ) -> None:
        self.scenario = scenario
        self.bag_compression = BAG_COMPRESSION[bag_compression]
        self.validated = scenario.validate()
        self.bag = bag
        self.report = bag / REPORT_DIR
        self.staging = bag.parent / f'.{bag.name}.report'
        self.console = console
        self.timeout_s = timeout_s
        self.procs: dict[str, _Proc] = {}
        self.router: _Proc | None = None
        self.recorder: _Proc | None = None
        self.state = _RunState()
        self.lock = threading.Lock()
        self.first_start_wall: float | None = None
        self.end_wall: float | None = None
        self.end_reason = ''
        self.problems: list[str] = []
        self.exit_codes: dict[str, int | None] = {}
        self._death_wall: float | None = None
        self._node_params_file: Path | None = None
        self._recorder_qos_file: Path | None = None
        self._dt_ns = period_ns(
            'control_period_s',
            float(self.validated.get('needle_plant', {}).get('control_period_s', 0.01)),
        )
        self._recorder_storage_file: Path | None = None
        self._depth_limit_m = float(
            self.validated.get('needle_plant', {}).get('depth_limit_m', math.inf)
        )
        self.resources: dict[str, dict[str, float]] = {}  # per process: cpu_s, rss_mib, ...
        #: per node, what it skipped ('dropped <topic>', 'transport <topic>': count)
        self.dropped: dict[str, dict[str, int]] = {}
        self.interrupted = False
        self._node: Any = None
        self._watcher: Any = None  # needle_bringup.watcher_node.RunWatcher

    # ---- starting

    def _log_dir(self) -> Path:
        return (self.report if self.report.is_dir() else self.staging) / 'logs'

    def _spawn(self, name: str, argv: list[str], *, node: bool = False) -> _Proc:
        """Start a process with its output in logs/<name>.log.

        Node processes start with SIGINT / SIGTERM blocked: a stop sent while the interpreter
        starts stays pending until the node's entry point handles it (needle_plant.run_node),
        so it ends with exit 0, never with a KeyboardInterrupt traceback.
        """
        log_path = self._log_dir() / f'{name}.log'
        log = log_path.open('wb')
        if self.first_start_wall is None:
            self.first_start_wall = time.monotonic()
        # Own session: a Ctrl-C in the terminal reaches only this process, which then stops
        # the others in order.
        with stop_signals_blocked() if node else contextlib.nullcontext():
            popen = subprocess.Popen(
                argv,
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                env=_child_env(),
                start_new_session=True,
            )
        return _Proc(name, popen, log_path, log)

    def _ensure_router(self) -> None:
        from needle_bringup.watcher_node import router_check

        check = router_check()
        if check is None:
            return  # real ROS 2: the user runs rmw_zenohd (or uses another middleware)
        router_answers, endpoints = check
        if router_answers(1.0):
            return
        from needle_bringup.watcher_node import ROUTER_MODULE

        argv = [sys.executable, '-m', ROUTER_MODULE]
        for endpoint in endpoints:
            argv += ['--listen', endpoint]
        self.console.print(f'starting a Zenoh router on {", ".join(endpoints)}')
        self.router = self._spawn(ROUTER_NAME, argv)
        deadline = time.monotonic() + ROUTER_TIMEOUT_S
        while time.monotonic() < deadline:
            if self.router.poll() is not None:
                raise RunError(
                    f'the Zenoh router exited with code {self.router.exit_code}:\n'
                    f'{_tail(self.router.log_path)}'
                )
            if router_answers(0.5):
                return
        raise RunError(f'the Zenoh router did not answer within {ROUTER_TIMEOUT_S} s')

    def _start_recorder(self) -> None:
        # The QoS each topic is recorded with, explicitly (rosbag2's adapted default keeps 10
        # messages per topic and lost the first ~50 ms of a burst); beside the bag, so the path
        # does not move while the recorder reads it, and copied into the report.
        qos_file = self.staging.parent / f'.{self.bag.name}.{RECORDER_QOS_FILE}'
        text = yaml.safe_dump(topics.recorder_qos_overrides(), sort_keys=False)
        qos_file.write_text(text, 'utf8')
        (self.staging / RECORDER_QOS_FILE).write_text(text, 'utf8')
        self._recorder_qos_file = qos_file
        storage_file = self.staging.parent / f'.{self.bag.name}.{RECORDER_STORAGE_FILE}'
        text = yaml.safe_dump(self.bag_compression, sort_keys=False)
        storage_file.write_text(text, 'utf8')
        (self.staging / RECORDER_STORAGE_FILE).write_text(text, 'utf8')
        self._recorder_storage_file = storage_file
        argv = [
            *_ros2_command(),
            *record_arguments(str(self.bag), str(qos_file), storage_file=str(storage_file)),
        ]
        self.recorder = self._spawn(RECORDER_NAME, argv)

    def _wait_bag_created(self) -> None:
        """Wait until the recorder has made the bag folder, then move the report into it."""
        deadline = time.monotonic() + BAG_CREATE_TIMEOUT_S
        recorder = self.recorder
        assert recorder is not None  # started before this wait
        while not self.bag.is_dir():
            if recorder.poll() is not None:
                raise RunError(
                    f'the recorder exited with code {recorder.exit_code}:\n'
                    f'{_tail(recorder.log_path)}'
                )
            if time.monotonic() > deadline:
                raise RunError(
                    f'the recorder did not create {self.bag} within {BAG_CREATE_TIMEOUT_S} s'
                )
            time.sleep(_POLL_S)
        # Open log files keep working across the rename (same file system); the paths of the
        # logs move with it (a dead node's log tail is read from where the log is now).
        self.staging.rename(self.report)
        for proc in [*self.procs.values(), self.recorder, self.router]:
            if proc is not None:
                proc.log_path = self.report / 'logs' / proc.log_path.name

    def _start_nodes(self) -> None:
        # The nodes start while the recorder is still creating the bag (their imports are
        # most of the start-up), so they read a params file whose path does not move; the
        # copy in the report is the same file content.
        params = self.staging.parent / f'.{self.bag.name}.params.yaml'
        shutil.copyfile(self.staging / 'params.yaml', params)
        self._node_params_file = params
        for name in self.scenario.nodes:
            argv = [
                sys.executable,
                '-m',
                NODE_MODULES[name],
                '--ros-args',
                '--params-file',
                str(params),
                '-p',
                'use_sim_time:=true',
            ]
            self.procs[name] = self._spawn(name, argv, node=True)

    def _open_watcher(self) -> None:
        from needle_bringup.watcher_node import RunWatcher

        self._watcher = RunWatcher(
            RUN_NODE_NAME,
            {
                '/needle/tip_pose/ground_truth': self._on_truth,
                '/needle/joint_commands': self._on_command,
                '/needle/controller/state': self._on_state,
            },
        )
        self._node = self._watcher.node
        self._end_guard = self._watcher.end_guard

    def _end_met(self, before: tuple[int | None, ...]) -> None:
        """Wake the watch loop when a callback set an end stamp (lock held)."""
        s = self.state
        if (s.depth_end_ns, s.time_end_ns, s.done_ns, s.limit_end_ns) != before:
            self._end_guard.trigger()

    def _on_tick_grid(self, stamp: int) -> bool:
        """True for a stamp on the tick grid (anything else is not the plant's; the watcher reads
        by the nodes' rules, so garbage on a topic cannot end or stall a run)."""
        try:
            tick_index(stamp, self._dt_ns)
        except TickError:
            return False
        return True

    def _on_truth(self, data: bytes) -> None:
        try:
            stamp, p, _R = codecs.cdr_pose_stamped(data)
        except codecs.MessageError:
            return
        if not self._on_tick_grid(stamp):
            return
        z = float(p[2])
        with self.lock:
            s = self.state
            before = (s.depth_end_ns, s.time_end_ns, s.done_ns, s.limit_end_ns)
            if s.first_tick_wall is None:
                s.first_tick_wall = time.monotonic()
            s.truth.setdefault(stamp, z)
            if stamp > s.last_truth_ns:
                s.last_truth_ns, s.last_depth_m = stamp, z
                s.last_truth_wall = time.monotonic()
            self._judge(stamp)
            self._end_met(before)

    def _on_command(self, data: bytes) -> None:
        try:
            stamp, _names = codecs.cdr_joint_names(data)
        except codecs.MessageError:
            return
        if not self._on_tick_grid(stamp):
            return
        with self.lock:
            s = self.state
            before = (s.depth_end_ns, s.time_end_ns, s.done_ns, s.limit_end_ns)
            s.commands.add(stamp)
            self._judge(stamp)
            self._end_met(before)

    def _judge(self, stamp: int) -> None:
        """Record which end rule tick `stamp` meets once its truth and command are both seen
        (called with the lock held; incremental, so the watch loop stays cheap)."""
        s, end = self.state, self.scenario.end
        if stamp not in s.commands or stamp not in s.truth:
            return
        if end.depth_m > 0.0 and s.truth[stamp] >= end.depth_m and s.depth_end_ns is None:
            s.depth_end_ns = stamp
        if stamp >= round(end.time_limit_s * 1e9) and s.time_end_ns is None:
            s.time_end_ns = stamp
        if s.truth[stamp] >= self._depth_limit_m and s.limit_end_ns is None:
            s.limit_end_ns = stamp  # the plant's safety limit: it stops stepping there

    def _on_state(self, data: bytes) -> None:
        """diagnostic_msgs/DiagnosticArray: the 'done' value of the 'needle_controller' status."""
        string = codecs.cdr_string
        try:
            order, stamp, offset = codecs.cdr_header(data)
            offset = 4 + ((offset - 4 + 3) & ~3)
            (n_status,) = struct.unpack_from(order + 'I', data, offset)
            offset += 4
            done = False
            for _ in range(n_status):
                offset += 1  # level (octet)
                name, offset = string(data, order, offset)
                _message, offset = string(data, order, offset)
                _hardware_id, offset = string(data, order, offset)
                offset = 4 + ((offset - 4 + 3) & ~3)
                (n_values,) = struct.unpack_from(order + 'I', data, offset)
                offset += 4
                for _ in range(n_values):
                    key, offset = string(data, order, offset)
                    value, offset = string(data, order, offset)
                    if name == b'needle_controller' and key == b'done':
                        with contextlib.suppress(ValueError):
                            done = done or float(value) >= 0.5
        except (struct.error, ValueError):  # codecs.MessageError is a ValueError
            return
        if not done or not self._on_tick_grid(stamp):
            return
        with self.lock:
            s = self.state
            before = (s.depth_end_ns, s.time_end_ns, s.done_ns, s.limit_end_ns)
            if s.done_ns is None or stamp < s.done_ns:
                s.done_ns = stamp
            self._end_met(before)

    def _spin(self, timeout_s: float = _POLL_S) -> None:
        self._watcher.spin_once(timeout_s)

    def _check_processes(self, *, grace_s: float = 0.0) -> None:
        """Raise RunError when a process has exited. With grace_s, the run goes on for that
        long (wall) after the first death, so the reaction of the others (the controller's
        watchdog stopping the insertion) is recorded in the bag."""
        for proc in [*self.procs.values(), self.recorder, self.router]:
            if proc is not None and proc.poll() is not None:
                now = time.monotonic()
                if self._death_wall is None:
                    self._death_wall = now
                    self.console.print(
                        f'{proc.name} exited with code {proc.exit_code}; stopping the run'
                        + (f' in {grace_s:.1f} s' if grace_s > 0 else ''),
                        style='red',
                    )
                if proc.name in (RECORDER_NAME, ROUTER_NAME) or now - self._death_wall >= grace_s:
                    proc.reported = True
                    raise RunError(
                        f'{proc.name} exited early with code {proc.exit_code}; last lines of '
                        f'{proc.log_path}:\n{_tail(proc.log_path)}'
                    )

    def _death_grace_s(self) -> float:
        """How long a run goes on after a node died: in realtime pacing, the controller's
        watchdog timeout (scaled to wall time) plus a margin; in lockstep nothing moves."""
        if self.scenario.pacing != 'realtime':
            return 0.0
        timeout = float(self.validated.get('needle_controller', {}).get('watchdog_timeout_s', 0.5))
        return timeout / float(self.scenario.realtime_factor or 1.0) + DEATH_MARGIN_S

    def _check_interrupt(self) -> None:
        if self.interrupted:
            raise _InterruptedError

    def _graph_ready(self: _GraphProbe) -> str | None:
        """None when everything is matched; otherwise what is still missing."""
        node = self._node
        present = {n for n, _ns in node.get_node_names_and_namespaces()}
        missing = [n for n in self.scenario.nodes if n not in present]
        if RECORDER_NODE_NAME not in present:
            missing.append(RECORDER_NODE_NAME)
        if missing:
            return f'nodes not in the graph yet: {", ".join(missing)}'
        for name in self.scenario.nodes:
            pubs = {t for t, _ in node.get_publisher_names_and_types_by_node(name, '/')}
            subs = {t for t, _ in node.get_subscriber_names_and_types_by_node(name, '/')}
            for topic in EXPECTED_PUBLISHES.get(name, ()):
                if topic not in pubs:
                    return f'{name} does not publish {topic} yet'
            for topic in self._expected_subscriptions(name):
                if topic not in subs:
                    return f'{name} does not subscribe to {topic} yet'
        for name in self.scenario.nodes:
            for topic, _types in node.get_publisher_names_and_types_by_node(name, '/'):
                if any(part.startswith('_') for part in topic.split('/') if part):
                    continue  # hidden topics are not recorded with -a
                subs = node.get_subscriptions_info_by_topic(topic)
                if not any(s.node_name == RECORDER_NODE_NAME for s in subs):
                    return f'the recorder does not subscribe to {topic} ({name}) yet'
        if node.count_services(START_SERVICE) < 1:
            return f'{START_SERVICE} is not offered yet'
        return None

    def _expected_subscriptions(self: _GraphProbe, name: str) -> tuple[str, ...]:
        wanted = EXPECTED_SUBSCRIBES.get(name, ())
        if name == 'needle_tracker':
            feedback = self.validated.get('needle_tracker', {}).get('feedback')
            if feedback == 'ultrasound':
                wanted += ('/ultrasound/image', '/ultrasound/probe_pose')
            elif feedback is not None:
                wanted += ('/needle/tip_pose/ground_truth',)
            coil = self.validated.get('needle_tracker', {}).get('em_coil_offset_m', 0.0)
            if feedback == 'em' and coil > 0.0:
                wanted += ('/needle/em_coil_pose/ground_truth',)
        return wanted

    def _wait_ready(self) -> None:
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        missing: str | None = 'nothing checked yet'
        while time.monotonic() < deadline:
            self._check_interrupt()
            self._check_processes()
            missing = self._graph_ready()
            if missing is None:
                return
            self._spin(0.1)
        raise RunError(f'startup did not complete within {STARTUP_TIMEOUT_S} s: {missing}')

    def _call_start(self) -> None:
        future = self._watcher.trigger_async(START_SERVICE, START_CALL_TIMEOUT_S)
        if future is None:
            raise RunError(f'{START_SERVICE} did not become available')
        deadline = time.monotonic() + START_CALL_TIMEOUT_S
        while not future.done():
            self._check_interrupt()
            self._check_processes()
            if time.monotonic() > deadline:
                raise RunError(f'{START_SERVICE} did not answer within {START_CALL_TIMEOUT_S} s')
            self._spin()
        response = future.result()
        if response is None or not response.success:
            message = getattr(response, 'message', '')
            raise RunError(f'{START_SERVICE} refused to start: {message!r}')

    # ---- the run

    def _end_reached(self) -> str | None:
        end = self.scenario.end
        with self.lock:
            s = self.state
            if end.controller_done and s.done_ns is not None:
                return 'controller done'
            if s.depth_end_ns is not None:
                return 'depth reached'
            if s.time_end_ns is not None:
                return 'time limit'
            if s.limit_end_ns is not None:
                self.problems.append(
                    f"the tip reached the plant's safety depth limit depth_limit_m = "
                    f'{self._depth_limit_m} m at t = {s.limit_end_ns * 1e-9:.3f} s before the '
                    "scenario's end rule held"
                )
                return 'depth limit'
            last = s.last_truth_wall
        if self.scenario.pacing == 'max' and last is not None and time.monotonic() - last > STALL_S:
            self.problems.append(
                f'the lockstep graph stalled: no new tick for {STALL_S:.0f} s of wall time '
                f'after t = {max(self.state.last_truth_ns, 0) * 1e-9:.3f} s (see the node logs)'
            )
            return 'stalled'
        return None

    def _watch(self) -> str:
        end = self.scenario.end
        by_depth = end.depth_m > 0.0
        total = end.depth_m * 1e3 if by_depth else end.time_limit_s
        unit = 'mm' if by_depth else 's'
        bar = Progress(
            TextColumn(f'[bold]{self.scenario.name}'),
            BarColumn(),
            TextColumn('{task.completed:.1f}/{task.total:.1f} ' + unit),
            TextColumn('sim {task.fields[sim]:.2f} s'),
            TimeElapsedColumn(),
            console=self.console,
            transient=False,
        )
        wall_deadline = None
        with bar:
            task = bar.add_task('run', total=total, sim=0.0)
            while True:
                self._check_interrupt()
                self._spin()
                self._check_processes(grace_s=self._death_grace_s())
                with self.lock:
                    sim = max(self.state.last_truth_ns, 0) * 1e-9
                    depth_mm = self.state.last_depth_m * 1e3
                    started = self.state.first_tick_wall
                if started is not None and wall_deadline is None and self.timeout_s:
                    wall_deadline = started + self.timeout_s
                bar.update(task, completed=min(depth_mm if by_depth else sim, total), sim=sim)
                reason = self._end_reached()
                if reason is not None:
                    self.end_wall = time.monotonic()
                    return reason
                if wall_deadline is not None and time.monotonic() > wall_deadline:
                    self.end_wall = time.monotonic()
                    return 'wall timeout'

    def execute(self) -> str:
        """Run to the end rule; returns the end reason. Always leaves everything stopped."""
        self.staging.mkdir(parents=True)
        (self.staging / 'logs').mkdir()
        self.scenario.write_params_file(self.staging / 'params.yaml')
        self.scenario.write_scenario_file(self.staging / SCENARIO_FILE)
        previous = signal.signal(signal.SIGINT, self._on_sigint)
        try:
            self._ensure_router()
            self._start_recorder()
            self._start_nodes()
            self._open_watcher()
            self._wait_bag_created()
            self._wait_ready()
            self._call_start()
            self.end_reason = self._watch()
        except _InterruptedError:
            self.end_reason = 'interrupted'
        except RunError as err:
            self.end_reason = 'failed'
            self.problems.append(str(err))
        finally:
            if self.end_wall is None:
                self.end_wall = time.monotonic()
            self.shutdown()
            signal.signal(signal.SIGINT, previous)
        return self.end_reason

    def _on_sigint(self, signum: int, frame: Any) -> None:
        self.interrupted = True

    # ---- stopping

    def _stop(self, proc: _Proc) -> None:
        if proc.poll() is None:
            usage = None
            with contextlib.suppress(ValueError):  # a /proc format we do not know: no figure
                usage = process_usage(proc.popen.pid)
            if usage is not None:
                self.resources[proc.name] = usage
            with contextlib.suppress(ProcessLookupError):
                proc.popen.send_signal(signal.SIGINT)
            try:
                proc.popen.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.problems.append(
                    f'{proc.name} did not stop within {STOP_TIMEOUT_S} s of SIGINT; sent SIGTERM'
                )
                proc.popen.terminate()
                try:
                    proc.popen.wait(timeout=KILL_TIMEOUT_S)
                except subprocess.TimeoutExpired:
                    self.problems.append(f'{proc.name} ignored SIGTERM; killed')
                    proc.popen.kill()
                    proc.popen.wait(timeout=KILL_TIMEOUT_S)
            proc.exit_code = proc.popen.returncode
        proc.log.close()
        self.exit_codes[proc.name] = proc.exit_code
        if proc.exit_code != 0 and not proc.reported:  # an early exit is reported already
            self.problems.append(
                f'{proc.name} exited with code {proc.exit_code}; last lines of '
                f'{proc.log_path}:\n{_tail(proc.log_path)}'
            )

    def _drain_recorder(self, proc: _Proc) -> None:
        """Wait until the recorder runs and has read every byte queued to it (see procfs).

        Called when the run has ended and again after the nodes exited: what is left are
        samples a stopped or starved recorder has not read yet, which stopping the nodes or
        the recorder now would lose. The queues must be found empty on consecutive polls (a
        graph still publishing, e.g. real-time pacing, passes as soon as the recorder keeps up).
        """
        deadline = time.monotonic() + RECORDER_DRAIN_TIMEOUT_S
        quiet = 0
        state = queues = None
        while proc.poll() is None and time.monotonic() < deadline:
            state = process_state(proc.popen.pid)
            queues = socket_queues(proc.popen.pid)
            if state is None or queues is None:
                return  # gone, or no /proc: nothing to wait for
            running = state not in ('T', 't')
            quiet = quiet + 1 if running and queues.empty else 0
            if quiet >= RECORDER_DRAIN_QUIET_POLLS:
                return
            time.sleep(_POLL_S)  # polling /proc: the kernel gives no event for this
        if proc.poll() is None:
            self.problems.append(
                f'the recorder had not read everything sent to it {RECORDER_DRAIN_TIMEOUT_S:g} s '
                f'after the run ended (state {state}, {queues}); stopped it anyway'
            )

    def shutdown(self) -> None:
        for path in (
            self._node_params_file,
            self._recorder_qos_file,
            self._recorder_storage_file,
        ):
            if path is not None:
                path.unlink(missing_ok=True)  # read at start; the report has a copy
        self._node_params_file = self._recorder_qos_file = self._recorder_storage_file = None
        order = [n for n in SHUTDOWN_ORDER if n in self.procs]
        order += [n for n in self.procs if n not in order]
        if self.recorder is not None and self.end_reason not in ('interrupted', 'failed'):
            # before the nodes stop: a node's samples still queued towards a stopped or slow
            # recorder would go with the node's session
            self._drain_recorder(self.recorder)
        for name in order:
            self._stop(self.procs[name])
        if self._watcher is not None:
            self._watcher.drain()
            self.dropped = {
                node: {key: int(value) for key, value in values.items() if value.isdigit()}
                for node, values in self._watcher.diagnostics.items()
            }
            self._watcher.close()
            self._watcher = None
            self._node = None
        if self.recorder is not None:
            self._drain_recorder(self.recorder)
            self._stop(self.recorder)
        if self.router is not None:
            self._stop(self.router)
        if self.staging.is_dir() and not self.report.exists():
            # The recorder never created the bag: keep the logs where people look for them.
            self.report.parent.mkdir(parents=True, exist_ok=True)
            with contextlib.suppress(OSError):
                self.staging.rename(self.report)

    # ---- timing

    def startup_s(self) -> float | None:
        start, first = self.first_start_wall, self.state.first_tick_wall
        return None if start is None or first is None else first - start

    def wall_time_s(self) -> float | None:
        first = self.state.first_tick_wall
        return None if first is None or self.end_wall is None else self.end_wall - first


# --------------------------------------------------------------------------------- verb


def prepare(args: argparse.Namespace) -> tuple[Scenario, Path]:
    """Scenario with overrides, validated, and the bag folder; raises ScenarioError."""
    scenario = load_scenario(args.scenario)
    pacing, factor = args.rate if args.rate is not None else (None, None)
    scenario = scenario.with_overrides(
        seed=args.seed,
        pacing=pacing,
        realtime_factor=factor,
        realism=getattr(args, 'realism', None),
    )
    scenario.validate()
    bag = args.bag if args.bag is not None else default_bag_dir(scenario.name)
    if bag.exists():
        raise ScenarioError(f"bag folder '{bag}' already exists; choose another with --bag DIR")
    staging = bag.parent / f'.{bag.name}.report'
    if staging.exists():
        raise ScenarioError(f"staging folder '{staging}' exists (an earlier run?); remove it")
    return scenario, bag


def run(args: argparse.Namespace, console: Console) -> int:
    """`needle run`; returns the exit status."""
    try:
        scenario, bag = prepare(args)
    except ScenarioError as err:
        console.print(f'error: {err}', style='red')
        return EXIT_USAGE
    if getattr(args, 'in_process', False):
        return _run_in_process(args, console, scenario)
    bag.parent.mkdir(parents=True, exist_ok=True)
    console.print(f'scenario {scenario.name}: {scenario.description}')
    console.print(
        f'seed {scenario.seed}, realism {scenario.realism}, pacing {scenario.pacing}'
        + (f' x{scenario.realtime_factor:g}' if scenario.pacing == 'realtime' else '')
        + f', nodes: {", ".join(scenario.nodes)}'
    )
    orch = Orchestrator(
        scenario,
        bag,
        console,
        timeout_s=args.timeout,
        bag_compression=getattr(args, 'bag_compression', 'default'),
    )
    try:
        view = live_view.start(args, scenario, bag, console)
    except live_view.LiveViewError as err:
        console.print(f'error: {err}', style='red')
        return EXIT_USAGE
    try:
        reason = orch.execute()
    finally:
        live_view.stop(view, bag, console, orch.resources, process_usage)
    out: dict[str, Any] = {
        'bag': str(bag),
        'scenario': scenario.name,
        'seed': scenario.seed,
        'pacing': scenario.pacing,
        'realism': scenario.realism,
        'end_reason': reason,
        'startup_s': orch.startup_s(),
        'wall_time_s': orch.wall_time_s(),
        'exit_codes': orch.exit_codes,
        'processes': orch.resources,
        'dropped': orch.dropped,
        'problems': orch.problems,
        'paper': scenario.paper,
    }
    for problem in orch.problems:
        console.print(f'error: {problem}', style='red')
    if reason == 'interrupted':
        code = EXIT_INTERRUPTED
        console.print('interrupted: every process stopped in order', style='yellow')
    elif reason == 'failed' or orch.problems:
        code = EXIT_DIED
    else:
        code = EXIT_TIMEOUT if reason == 'wall timeout' else EXIT_OK
        live_view.write_scene(args, bag, console, out)
        code = _analyze(args, console, bag, out) or code
    _write_run_json(args, console, bag, out)
    console.print(f'bag: {bag}')
    console.print(f'report: {bag / REPORT_DIR}')
    return code


def _run_in_process(args: argparse.Namespace, console: Console, scenario: Scenario) -> int:
    """`needle run --in-process`: the scenario's cores without processes or topics."""
    from types import SimpleNamespace

    from needle_bringup.analysis import metrics_table
    from needle_bringup.inprocess import run_scenario

    console.print(
        f'scenario {scenario.name} (in process, realism {scenario.realism}): {scenario.description}'
    )
    t0 = time.monotonic()
    result = run_scenario(scenario)
    wall = time.monotonic() - t0
    est = result.estimate_m[:, :2] - result.tip_m[:, :2]
    view = SimpleNamespace(
        bag=Path(f'{scenario.name} (in process)'),
        end_reason=result.end_reason,
        sim_time_s=float(result.t_s[-1]),
        metrics=result.metrics,
        estimate_rms_mm=float(np.sqrt(np.mean(np.sum(est * est, axis=1))) * 1e3),
        t_s=result.t_s,
    )
    console.print(metrics_table(view, scenario.paper))
    out = {
        'in_process': True,
        'scenario': scenario.name,
        'seed': scenario.seed,
        'realism': scenario.realism,
        'end_reason': result.end_reason,
        'sim_time_s': view.sim_time_s,
        'wall_time_s': wall,
        'metrics': result.metrics.as_dict(),
        'estimate_rms_mm': view.estimate_rms_mm,
        'sensing': result.sensing,
        'paper': scenario.paper,
    }
    if args.json:
        from needle_bringup.studies.common import write_json

        write_json(args.json, out)
        console.print(f'json: {args.json}')
    return EXIT_OK


def _analyze(args: argparse.Namespace, console: Console, bag: Path, out: dict[str, Any]) -> int:
    from needle_bringup.analysis import AnalysisError, analyze_bag, metrics_table

    try:
        result = analyze_bag(bag)
    except (AnalysisError, ImportError) as err:
        console.print(f'error: cannot analyse {bag}: {err}', style='red')
        out['problems'].append(f'analysis: {err}')
        return EXIT_DIED
    console.print(metrics_table(result, out.get('paper')))
    out['sim_time_s'] = result.sim_time_s
    out['metrics'] = result.metrics.as_dict()
    out['estimate_rms_mm'] = result.estimate_rms_mm
    out['messages'] = dict(result.messages)
    out['skipped'] = dict(result.skipped)
    out['analysis_end_reason'] = result.end_reason
    if not args.no_plots:
        from needle_bringup import plots

        out['plots'] = [str(p) for p in plots.write_plots(result, bag / REPORT_DIR)]
        console.print('plots: ' + ', '.join(out['plots']))
    return EXIT_OK


def _write_run_json(args: argparse.Namespace, console: Console, bag: Path, out: dict) -> None:
    from needle_bringup.studies.common import write_json

    report = bag / REPORT_DIR
    if report.is_dir():
        write_json(report / 'run.json', out)
    if args.json:
        write_json(args.json, out)
        console.print(f'json: {args.json}')
