"""Faults injected into a running graph (real processes, `needle run`, private router/domain).

The reference is one undisturbed lockstep run of the short Fallahi scenario (seed 3); each
fault runs the same scenario and seed and compares what must not change: the trajectory (tip
poses and estimates bit for bit), the commands the plant acted on, and the bag's counts.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from needle_bringup.analysis import analyze_bag
from needle_plant import codecs

HERE = Path(__file__).resolve().parent
SCENARIOS = HERE / 'scenarios'
FIXTURES = HERE / 'fixtures'
NEEDLE = str(Path(sys.executable).with_name('needle'))
RUN_TIMEOUT_S = 300.0
SEED = '3'


def run_args(bag: Path, scenario: str = 'short_fallahi') -> list[str]:
    return [
        NEEDLE,
        'run',
        str(SCENARIOS / f'{scenario}.yaml'),
        '--seed',
        SEED,
        '--bag',
        str(bag),
        '--no-plots',
    ]


def mcap_counts(bag: Path) -> dict[str, int]:
    counts: dict[str, int] = {}
    for mcap_file in bag.glob('*.mcap'):
        with mcap_file.open('rb') as f:
            for _schema, channel, _message in make_reader(f).iter_messages():
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def valid_commands(bag: Path) -> dict[int, bytes]:
    """stamp -> payload of the first command the plant would accept (codecs + finite/NaN)."""
    out: dict[int, bytes] = {}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == '/needle/joint_commands']
        for conn, _t, raw in reader.messages(connections=conns):
            try:
                msg = reader.deserialize(raw, conn.msgtype)
                cmd = codecs.joint_command(msg)
            except Exception:
                continue
            if any(np.isinf(cmd)):
                continue
            out.setdefault(codecs.stamp_ns(msg.header), bytes(raw))
    return out


def run_json(bag: Path) -> dict:
    return json.loads((bag / 'report' / 'run.json').read_text())


@pytest.fixture(scope='module')
def reference(tmp_path_factory, zenoh_router, graph_env):
    """The undisturbed run every fault is compared with."""
    bag = tmp_path_factory.mktemp('reference') / 'run'
    proc = subprocess.run(
        run_args(bag),
        env=graph_env(211),
        capture_output=True,
        text=True,
        timeout=RUN_TIMEOUT_S,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return bag, analyze_bag(bag), mcap_counts(bag), valid_commands(bag)


def test_garbage_on_every_subscribed_topic_changes_nothing(
    tmp_path, zenoh_router, reference, graph_env
):
    """A raw Zenoh peer sends garbage on every topic a node subscribes to (random bytes,
    truncated CDR, another type, NaN / inf, wrong joint names, an oversized image, missing /
    short / corrupt attachments), stamped with the current tick, at 1 kHz for 10 s of wall time
    (at most until t = 4 s of the 6 s run): no node dies, each counts what it skipped, the
    trajectory and the commands equal the undisturbed run's, the recorder stores what
    rmw_zenoh subscribers accept (valid attachments) and nothing else, and the analysis skips
    what it cannot use, with counts."""
    _ref_bag, ref, ref_counts, ref_cmds = reference
    env = graph_env(212)
    bag = tmp_path / 'garbage'
    peer = subprocess.Popen(
        [
            sys.executable,
            str(FIXTURES / 'garbage_peer.py'),
            zenoh_router.endpoint,
            env['ROS_DOMAIN_ID'],
            '1000',
            '10',
            '4.0',
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert peer.stdout.readline().strip() == 'READY'
        proc = subprocess.run(
            run_args(bag), env=env, capture_output=True, text=True, timeout=RUN_TIMEOUT_S
        )
        out, _ = peer.communicate(timeout=60.0)
    finally:
        if peer.poll() is None:
            peer.kill()
            peer.wait()
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert out.rstrip().endswith('DONE'), out[-2000:]
    sent: dict[str, dict[str, int]] = {}
    for line in out.splitlines():
        if line.startswith('SENT '):
            _, topic, kind, n = line.split()
            sent.setdefault(topic, {})[kind] = int(n)
    assert sum(sum(k.values()) for k in sent.values()) > 2000, sent  # it did send for a while

    # the valid stream is unchanged: same trajectory, same commands acted on
    result = analyze_bag(bag)
    np.testing.assert_array_equal(result.tip_m, ref.tip_m)
    np.testing.assert_array_equal(result.estimate_m, ref.estimate_m)
    assert valid_commands(bag) == ref_cmds
    assert result.metrics.as_dict() == ref.metrics.as_dict()

    # the recorder kept exactly the samples with a valid attachment (what rmw_zenoh delivers)
    counts = mcap_counts(bag)
    valid_kinds = ('random', 'truncated', 'other_type', 'nan', 'inf', 'wrong_names', 'oversized')
    for topic, kinds in sent.items():
        if topic == '/clock':
            continue  # its pre-roll count differs from run to run
        garbage = sum(n for k, n in kinds.items() if k in valid_kinds)
        assert counts.get(topic, 0) == ref_counts.get(topic, 0) + garbage, (topic, kinds)

    # every node counted what it skipped; the analysis skipped what it could not use
    dropped = run_json(bag)['dropped']
    for node, topic in (
        ('needle_plant', '/needle/joint_commands'),
        ('needle_imager', '/needle/tip_pose/ground_truth'),
        ('needle_tracker', '/needle/joint_states'),
        ('needle_controller', '/needle/tip_estimate'),
    ):
        seen = dropped[node].get(f'dropped {topic}', 0) + dropped[node].get(f'transport {topic}', 0)
        assert seen > 0, (node, dropped[node])
    for topic in ('/needle/tip_pose/ground_truth', '/needle/joint_states', '/needle/tip_estimate'):
        assert result.skipped.get(topic, 0) > 0, result.skipped
    assert set(run_json(bag)['exit_codes'].values()) == {0}


# ------------------------------------------------------------------ stalls and deaths

PER_TICK = (
    '/needle/joint_states',
    '/needle/tip_pose/ground_truth',
    '/needle/joint_commands',
    '/needle/tip_estimate',
    '/needle/controller/state',
    '/needle/tracker/status',
    '/tf',
    '/ultrasound/image',
    '/ultrasound/probe_pose',
    '/needle/tracker/debug_image',
    '/needle/desired_path',
    '/needle/obstacles',
)
MODULES = {
    'needle_plant': 'needle_plant.plant_node',
    'needle_imager': 'needle_tracker.imager_node',
    'needle_tracker': 'needle_tracker.tracker_node',
    'needle_controller': 'needle_controller.controller_node',
    'recorder': 'record',  # `ros2 bag record ...`
}


class SimClock:
    """The graph's /clock, followed by a node in this process (an event to wait on)."""

    def __init__(self, zenoh_router, domain: int) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.node import Node
        from rosgraph_msgs.msg import Clock

        os.environ['ZENOH_CONFIG_OVERRIDE'] = f'connect/endpoints=["{zenoh_router.endpoint}"]'
        os.environ['ZENOH_ROUTER_CHECK_ATTEMPTS'] = '-1'
        self.context = Context()
        rclpy.init(args=[], context=self.context, domain_id=domain)
        ctx = self.context
        self.node = Node('fault_clock', context=ctx)
        self.t_ns = -1
        self._cond = threading.Condition()
        self.node.create_subscription(Clock, '/clock', self._on_clock, 10)
        from rclpy.executors import SingleThreadedExecutor

        self._executor = SingleThreadedExecutor(context=ctx)
        self._executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self._executor.spin_once(timeout_sec=0.05)

    def _on_clock(self, msg) -> None:
        with self._cond:
            self.t_ns = max(self.t_ns, msg.clock.sec * 10**9 + msg.clock.nanosec)
            self._cond.notify_all()

    def wait_past(self, t_s: float, timeout_s: float) -> bool:
        with self._cond:
            return self._cond.wait_for(lambda: self.t_ns >= t_s * 1e9, timeout_s)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self._executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def per_tick_counts(counts: dict[str, int]) -> dict[str, int]:
    return {t: counts.get(t, 0) for t in PER_TICK}


@pytest.mark.parametrize('name', sorted(MODULES))
def test_a_process_frozen_for_3_s_changes_nothing(
    name, tmp_path, zenoh_router, reference, graph_env, graph_pids
):
    """SIGSTOP for 3 s (wall) at a seeded random moment of the run, then SIGCONT: the run ends
    normally and the bag equals the undisturbed one topic for topic, command for command."""
    _ref_bag, ref, ref_counts, ref_cmds = reference
    domain = 213
    env = graph_env(domain)
    freeze_at_s = float(np.random.default_rng(sorted(MODULES).index(name)).uniform(0.3, 5.0))
    clock = SimClock(zenoh_router, domain)
    bag = tmp_path / 'frozen'
    run = subprocess.Popen(
        run_args(bag), env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    try:
        assert clock.wait_past(freeze_at_s, 180.0), 'the run did not reach the freeze time'
        pids = graph_pids(MODULES[name], env)
        assert len(pids) == 1, pids
        os.kill(pids[0], 19)  # SIGSTOP
        time.sleep(3.0)  # the fault: a 3 s freeze (not a wait for an event)
        os.kill(pids[0], 18)  # SIGCONT
        output = run.communicate(timeout=RUN_TIMEOUT_S)[0]
    finally:
        clock.close()
        if run.poll() is None:
            run.kill()
            run.wait()
    assert run.returncode == 0, (freeze_at_s, output[-3000:])
    assert valid_commands(bag) == ref_cmds
    assert per_tick_counts(mcap_counts(bag)) == per_tick_counts(ref_counts)
    np.testing.assert_array_equal(analyze_bag(bag).tip_m, ref.tip_m)


@pytest.mark.parametrize(
    'name', ['needle_controller', 'needle_imager', 'needle_plant', 'needle_tracker']
)
def test_a_node_killed_is_named_within_5_s_and_the_bag_is_whole(
    name, tmp_path, zenoh_router, ctx, graph_env, graph_pids
):
    """SIGKILL at a seeded random moment: `needle run` names the dead node within 5 s and
    exits 3; the bag (the recorder survives) holds every tick up to the kill, without a gap,
    readable as it is (no reindex needed)."""
    domain = 214
    env = graph_env(domain)
    kill_at_s = float(np.random.default_rng(10 + len(name)).uniform(0.3, 4.0))
    clock = SimClock(zenoh_router, domain)
    bag = tmp_path / 'killed'
    run = subprocess.Popen(
        run_args(bag), env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    named_at: list[float] = []
    lines: list[str] = []

    def read() -> None:
        for line in run.stdout:
            lines.append(line)
            if name in line and 'exited with code' in line and not named_at:
                named_at.append(time.monotonic())

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert clock.wait_past(kill_at_s, 180.0), 'the run did not reach the kill time'
        pids = graph_pids(MODULES[name], env)
        assert len(pids) == 1, pids
        os.kill(pids[0], 9)
        killed_at = time.monotonic()
        run.wait(timeout=RUN_TIMEOUT_S)
        reader.join(10.0)
    finally:
        clock.close()
        if run.poll() is None:
            run.kill()
            run.wait()
    output = ''.join(lines)
    assert run.returncode == 3, output[-3000:]
    assert named_at and named_at[0] - killed_at < 5.0, output[-3000:]
    with AnyReader([bag]) as reader:  # readable as it is: the recorder stopped cleanly
        stamps: dict[str, list[int]] = {}
        for conn, _t, raw in reader.messages():
            if conn.topic in ('/needle/joint_states', '/needle/joint_commands'):
                msg = reader.deserialize(raw, conn.msgtype)
                stamps.setdefault(conn.topic, []).append(codecs.stamp_ns(msg.header))
    for topic, got in stamps.items():
        assert sorted(got) == [k * 10_000_000 for k in range(len(got))], topic  # no gap
    # The plant's states and the controller's commands are recorded up to the kill. A killed
    # process loses what it had not yet written to its link toward the recorder (its link to
    # the plant may have carried it: a killed controller's last command or two moved the
    # plant but never reached the bag), so the commands may end a few ticks before the
    # states; never after them, and never with a gap.
    states, commands = len(stamps['/needle/joint_states']), len(stamps['/needle/joint_commands'])
    assert states - 5 <= commands <= states, (states, commands)
    assert states >= kill_at_s / 0.01 - 1


# ------------------------------------------------------------------ infrastructure


@pytest.fixture
def small_disk(tmp_path):
    """A 12 MB tmpfs (the short run records ~35 MB); skipped where mounting is not allowed."""
    mount = tmp_path / 'disk'
    mount.mkdir()
    done = subprocess.run(
        ['mount', '-t', 'tmpfs', '-o', 'size=12m', 'tmpfs', str(mount)],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        pytest.skip(f'cannot mount a small tmpfs here ({done.stderr.strip()}): needs root')
    try:
        yield mount
    finally:
        subprocess.run(['umount', '-l', str(mount)], capture_output=True)


def test_disk_full_is_reported_and_the_bag_is_readable_after_reindex(
    small_disk, tmp_path, zenoh_router, graph_env
):
    env = graph_env(215)
    bag = small_disk / 'bag'
    proc = subprocess.run(
        run_args(bag), env=env, capture_output=True, text=True, timeout=RUN_TIMEOUT_S
    )
    out = proc.stdout + proc.stderr
    assert proc.returncode == 3, out[-3000:]
    assert 'Traceback' not in out
    # the recorder says what happened (the cause, the path, how much got written), and
    # needle run names it (console lines are wrapped, run.json keeps the text whole)
    problems = '\n'.join(run_json(bag)['problems'])
    assert 'recorder exited early with code 1' in problems
    assert 'No space left on device (ENOSPC) after' in problems and str(bag) in problems
    assert 'bytes on disk' in problems and 'ros2 bag reindex' in problems
    codes = run_json(bag)['exit_codes']
    assert codes.pop('recorder') == 1 and set(codes.values()) == {0}, codes
    # what was flushed is readable after a reindex (on a disk with room)
    copy = tmp_path / 'copy'
    copy.mkdir()
    for f in bag.glob('*.mcap'):
        (copy / f.name).write_bytes(f.read_bytes())
    ros2 = str(Path(sys.executable).with_name('ros2'))
    reindex = subprocess.run(
        [ros2, 'bag', 'reindex', str(copy)], env=env, capture_output=True, text=True, timeout=60
    )
    assert reindex.returncode == 0, reindex.stderr
    with AnyReader([copy]) as reader:
        n = sum(1 for _ in reader.messages())
    assert n > 1000  # several seconds of the run


def test_the_router_needle_run_started_dies_and_is_named(tmp_path, graph_pids):
    """No router answers, so `needle run` starts one; it is killed mid-run: exit 3 with a
    message naming the router, a readable bag."""
    import socket

    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        port = sock.getsockname()[1]
    env = dict(os.environ)
    for name in ('ZENOH_SESSION_CONFIG_URI', 'ZENOH_ROUTER_CONFIG_URI'):
        env.pop(name, None)
    env['ZENOH_CONFIG_OVERRIDE'] = f'connect/endpoints=["tcp/127.0.0.1:{port}"]'
    env['ROS_DOMAIN_ID'] = '216'
    env['ZENOH_ROUTER_CHECK_ATTEMPTS'] = '1'
    env['PYTHONUNBUFFERED'] = '1'
    bag = tmp_path / 'no_router'
    run = subprocess.Popen(
        run_args(bag), env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    lines: list[str] = []
    started = threading.Event()

    def read() -> None:
        for line in run.stdout:
            lines.append(line)
            if 'short_fallahi' in line and 'mm' in line:  # the progress bar: the run is on
                started.set()

    threading.Thread(target=read, daemon=True).start()
    try:
        deadline = time.monotonic() + 180.0
        while not (bag / 'report' / 'logs' / 'needle_plant.log').is_file():
            assert time.monotonic() < deadline and run.poll() is None, ''.join(lines)
            time.sleep(0.05)
        log = bag / 'report' / 'logs' / 'needle_plant.log'
        while 'insertion started' not in log.read_text():
            assert time.monotonic() < deadline and run.poll() is None, ''.join(lines)
            time.sleep(0.05)
        routers = graph_pids('rclpy_zenoh.router', env)
        assert len(routers) == 1, routers
        os.kill(routers[0], 9)
        run.wait(timeout=RUN_TIMEOUT_S)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    time.sleep(0.2)  # the reader thread takes the last lines
    output = ''.join(lines)
    assert run.returncode == 3, output[-3000:]
    assert 'router exited early with code -9' in output, output[-3000:]
    with AnyReader([bag]) as reader:
        assert sum(1 for _ in reader.messages()) > 0


def _listening_sockets(pid: int) -> list[tuple[str, str]]:
    """(protocol, local address) of the listening TCP and bound UDP sockets of a process."""
    inodes = set()
    try:
        for fd in (Path('/proc') / str(pid) / 'fd').iterdir():
            try:
                target = os.readlink(fd)
            except OSError:
                continue
            if target.startswith('socket:['):
                inodes.add(target[8:-1])
    except OSError:
        return []
    out = []
    for proto in ('tcp', 'tcp6', 'udp', 'udp6'):
        try:
            rows = (Path('/proc') / str(pid) / 'net' / proto).read_text().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            fields = row.split()
            local, state, inode = fields[1], fields[3], fields[9]
            if inode not in inodes:
                continue
            if proto.startswith('tcp') and state != '0A':  # 0A: LISTEN
                continue
            out.append((proto, local))
    return out


def _is_loopback(proto: str, local: str) -> bool:
    address = local.split(':')[0]
    if proto.endswith('6'):
        return address in ('00000000000000000000000001000000', '0000000000000000FFFF00000100007F')
    return address == '0100007F'  # 127.0.0.1, little-endian hex


def test_nothing_listens_beyond_loopback(tmp_path, graph_pids):
    """A run with the router `needle run` starts: every listening socket of every process
    (router, recorder, nodes) is bound to 127.0.0.1 or ::1."""
    import socket

    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        port = sock.getsockname()[1]
    env = dict(os.environ)
    for name in ('ZENOH_SESSION_CONFIG_URI', 'ZENOH_ROUTER_CONFIG_URI', 'ZENOH_CONFIG_OVERRIDE'):
        env.pop(name, None)
    # the default connect endpoint is tcp/localhost:7447; a private port keeps runs apart
    env['ZENOH_CONFIG_OVERRIDE'] = f'connect/endpoints=["tcp/localhost:{port}"]'
    env['ROS_DOMAIN_ID'] = '217'
    env['ZENOH_ROUTER_CHECK_ATTEMPTS'] = '1'
    bag = tmp_path / 'loopback'
    run = subprocess.Popen(
        run_args(bag), env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    try:
        log = bag / 'report' / 'logs' / 'needle_plant.log'
        deadline = time.monotonic() + 180.0
        while not (log.is_file() and 'insertion started' in log.read_text()):
            assert time.monotonic() < deadline and run.poll() is None
            time.sleep(0.05)
        pids = [p for p in graph_pids('-m', env) + graph_pids('record', env)]
        sockets = {pid: _listening_sockets(pid) for pid in set(pids)}
    finally:
        output = run.communicate(timeout=RUN_TIMEOUT_S)[0]
    assert run.returncode == 0, output[-3000:]
    assert len(sockets) >= 7, sockets  # router, recorder, five nodes
    assert any(sockets.values()), sockets  # the router and the peers do listen
    outside = {pid: s for pid, s in sockets.items() if not all(_is_loopback(*x) for x in s)}
    assert not outside, outside
