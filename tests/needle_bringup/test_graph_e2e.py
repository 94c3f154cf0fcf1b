"""End to end: `needle run` starts the real node processes on a private router and records a bag.

Every test here runs the whole graph (router from the fixture, recorder, planner, controller,
tracker, imager, plant: one process each) through the `needle` console script, then reads the
bag with the `mcap` library and rosbags' AnyReader. Scenarios are cut-down paper cases under
tests/needle_bringup/scenarios/ so that each run takes seconds of simulated time.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from needle_bringup.analysis import analyze_bag
from needle_bringup.inprocess import run_scenario
from needle_bringup.scenario import load_scenario

HERE = Path(__file__).resolve().parent
SCENARIOS = HERE / 'scenarios'
NEEDLE = str(Path(sys.executable).with_name('needle'))
RUN_TIMEOUT_S = 240.0


def needle_run(
    env, bag: Path, scenario: str, *extra: str
) -> tuple[subprocess.CompletedProcess, dict]:
    out_json = bag.parent / f'{bag.name}.json'
    proc = subprocess.run(
        [
            NEEDLE,
            'run',
            str(SCENARIOS / f'{scenario}.yaml'),
            '--bag',
            str(bag),
            '--json',
            str(out_json),
            '--no-plots',
            *extra,
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=RUN_TIMEOUT_S,
    )
    data = json.loads(out_json.read_text()) if out_json.exists() else {}
    return proc, data


def mcap_counts(bag: Path) -> dict[str, int]:
    """Messages per topic, read with the mcap library (independent of rosbags)."""
    counts: dict[str, int] = {}
    for mcap_file in bag.glob('*.mcap'):
        with mcap_file.open('rb') as f:
            for _schema, channel, _message in make_reader(f).iter_messages():
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def stamped_payloads(bag: Path, topic: str) -> dict[int, list[bytes]]:
    """header stamp [ns] -> the payloads recorded with it (rosbags)."""
    out: dict[int, list[bytes]] = {}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        for conn, _t, raw in reader.messages(connections=conns):
            stamp = reader.deserialize(raw, conn.msgtype).header.stamp
            out.setdefault(stamp.sec * 10**9 + stamp.nanosec, []).append(bytes(raw))
    return out


def clock_values(bag: Path) -> list[int]:
    """/clock times [ns] in log-time order (rosbags)."""
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == '/clock']
        out = []
        for conn, _t, raw in reader.messages(connections=conns):
            clock = reader.deserialize(raw, conn.msgtype).clock
            out.append(clock.sec * 10**9 + clock.nanosec)
    return out


@pytest.fixture(scope='module')
def fallahi_runs(tmp_path_factory, zenoh_router, graph_env):
    """Two lockstep runs of the short Fallahi scenario with the same seed; several tests
    read them."""
    root = tmp_path_factory.mktemp('fallahi')
    runs = []
    for i in range(2):
        bag = root / f'run{i}'
        proc, data = needle_run(graph_env(221), bag, 'short_fallahi', '--seed', '3')
        assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
        runs.append((bag, data))
    return runs


def test_fallahi_run_records_every_topic_with_the_expected_counts(fallahi_runs) -> None:
    bag, data = fallahi_runs[0]
    # the recorder behaves as rosbag2's with --use-sim-time: it subscribes to nothing until
    # /clock shows a time above 0 (the plant's pre-roll), yet every tick is recorded
    recorder_log = (bag / 'report' / 'logs' / 'recorder.log').read_text()
    waiting = recorder_log.index('waiting for /clock before starting recording')
    found = recorder_log.index('Sim time /clock found, starting recording.')
    assert waiting < found < recorder_log.index("Subscribed to topic '/needle/joint_states'")
    counts = mcap_counts(bag)
    ticks = len(analyze_bag(bag).t_s)
    assert 590 <= ticks <= 610  # 12 mm at 2 mm/s, 10 ms ticks (+ the ticks the stage needs)
    # per tick: the plant's state, the tracker's estimate, the controller's command and state;
    # every stamp exactly once (the transport loses nothing, and nothing is re-sent)
    for topic in (
        '/needle/joint_states',
        '/needle/tip_pose/ground_truth',
        '/needle/joint_commands',
        '/needle/tip_estimate',
        '/needle/controller/state',
        '/needle/tracker/status',
    ):
        by_stamp = stamped_payloads(bag, topic)
        assert sorted(by_stamp) == [k * 10_000_000 for k in range(ticks)], topic
        assert counts[topic] == ticks, (topic, counts[topic], ticks)
    frames = (ticks + 4) // 5  # a frame every 5th tick (20 Hz images, 100 Hz control)
    for topic in ('/ultrasound/image', '/ultrasound/probe_pose', '/needle/tracker/debug_image'):
        stamps = sorted(stamped_payloads(bag, topic))
        assert stamps == [k * 50_000_000 for k in range(frames)], topic
        assert counts[topic] == frames, (topic, counts[topic])
    # zstd chunk compression (needle run's default)
    for mcap_file in bag.glob('*.mcap'):
        with mcap_file.open('rb') as f:
            chunks = make_reader(f).get_summary().chunk_indexes
        assert chunks and {c.compression for c in chunks} == {'zstd'}
    assert counts['/needle/desired_path'] == 1
    assert counts['/needle/obstacles'] == 1
    # /clock: every tick once, after the plant's pre-roll clocks (1 ns) before the start
    # (log times are sim time at receipt, so a pre-roll and tick 0 can sort either way)
    clocks = clock_values(bag)
    assert sorted(c for c in clocks if c != 1) == [k * 10_000_000 for k in range(ticks)]
    assert '/tf' in counts and counts['/tf'] == 2 * ticks  # the plant's and the tracker's
    # rosbags reads the same bag, message for message
    with AnyReader([bag]) as reader:
        seen = {}
        for conn, _t, _raw in reader.messages():
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
    assert seen == counts
    assert {
        t: n for t, n in data['messages'].items() if n
    } == counts  # metadata lists 0-count topics
    assert data['end_reason'] == 'depth reached'
    assert data['sim_time_s'] == pytest.approx((ticks - 1) * 0.01)
    assert set(data['processes']) >= {'needle_plant', 'needle_tracker', 'needle_controller'}


def test_fallahi_run_accuracy_is_in_the_expected_range(fallahi_runs) -> None:
    _bag, data = fallahi_runs[0]
    m = data['metrics']
    # ultrasound feedback, first 12 mm: the study gives max errors of ~0.2 mm (paper's
    # experiments: up to 1.5 mm over 140 mm); 0.5 mm would mean the loop is not closed well
    assert m['x']['max_mm'] < 0.5 and m['y']['max_mm'] < 0.5
    assert m['x']['mae_mm'] < 0.3 and m['y']['mae_mm'] < 0.3


def test_two_lockstep_runs_give_byte_identical_commands(fallahi_runs) -> None:
    (bag_a, _), (bag_b, _) = fallahi_runs
    # per stamp (a lockstep re-send may repeat a command unchanged in one of the runs)
    a = stamped_payloads(bag_a, '/needle/joint_commands')
    b = stamped_payloads(bag_b, '/needle/joint_commands')
    assert len(a) > 500
    assert {t: set(p) for t, p in a.items()} == {t: set(p) for t, p in b.items()}
    assert all(len(set(p)) == 1 for p in a.values())


def test_graph_run_equals_the_in_process_run_of_the_same_scenario(fallahi_runs) -> None:
    bag, _ = fallahi_runs[0]
    graph = analyze_bag(bag)
    scenario = load_scenario(SCENARIOS / 'short_fallahi.yaml').with_overrides(seed=3)
    local = run_scenario(scenario)
    assert graph.t_s.shape == local.t_s.shape
    # the same cores on the same inputs: bit-identical (any transport loss or reordering
    # would show here)
    np.testing.assert_array_equal(graph.tip_m, local.tip_m)
    np.testing.assert_array_equal(graph.estimate_m, local.estimate_m)
    np.testing.assert_array_equal(graph.rotation_rad, local.rotation_rad)
    assert graph.metrics.as_dict() == local.metrics.as_dict()


def test_rucker_target_run_ends_on_e_z_and_hits_the_target(
    tmp_path, zenoh_router, graph_env
) -> None:
    bag = tmp_path / 'rucker'
    proc, data = needle_run(graph_env(222), bag, 'short_rucker')
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert data['end_reason'] == 'controller done'
    counts = mcap_counts(bag)
    ticks = len(analyze_bag(bag).t_s)
    assert counts['/needle/joint_commands'] >= ticks
    assert counts['/needle/target'] >= 1
    assert '/ultrasound/image' not in counts  # EM feedback: no imager in this scenario
    # Rucker Table I: 0.46 mm mean with an EM tracker; our EM model + UKF gives ~0.02-0.1 mm
    assert data['metrics']['final_error_mm'] < 1.0
    local = run_scenario(load_scenario(SCENARIOS / 'short_rucker.yaml'))
    assert data['metrics']['final_error_mm'] == pytest.approx(local.metrics.final_error_mm)


def test_live_graph_switch_introspection_and_tracker_death(
    tmp_path, zenoh_router, ros2, graph_env, graph_pids
) -> None:
    """Realtime run: ros2 topic list/echo/hz on the live graph, a controller switch through
    ros2 param set, then SIGKILL of the tracker: the watchdog stops the insertion and
    `needle run` reports the dead node, exits non-zero and leaves a readable bag."""
    domain = 223
    env = graph_env(domain)
    bag = tmp_path / 'live'
    run = subprocess.Popen(
        [
            NEEDLE,
            'run',
            str(SCENARIOS / 'switch_em.yaml'),
            '--bag',
            str(bag),
            '--no-plots',
            '--json',
            str(tmp_path / 'live.json'),
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        # with the type given, echo waits for the first message (the graph is still starting)
        echo = ros2(
            env,
            'topic',
            'echo',
            '--once',
            '/needle/controller/state',
            'diagnostic_msgs/msg/DiagnosticArray',
            timeout=90.0,
        )
        assert echo.returncode == 0, echo.stderr
        assert 'fallahi_pwm_smc' in echo.stdout
        listed = ros2(env, 'topic', 'list', '-t')
        assert '/needle/tip_estimate [nav_msgs/msg/Odometry]' in listed.stdout
        assert '/needle/joint_commands [sensor_msgs/msg/JointState]' in listed.stdout
        hz = subprocess.Popen(
            [*ros2.command, 'topic', 'hz', '/needle/joint_states'],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        time.sleep(4.0)
        hz.send_signal(signal.SIGINT)
        hz_out = hz.communicate(timeout=10.0)[0]
        rates = [
            float(line.split()[-1])
            for line in hz_out.splitlines()
            if line.startswith('average rate:')
        ]
        assert rates, hz_out
        assert 80.0 < rates[-1] < 120.0  # 100 Hz ticks in realtime pacing x1
        switched = ros2(env, 'param', 'set', '/needle_controller', 'controller_type', 'rucker_smc')
        assert 'Set parameter successful' in switched.stdout, switched.stdout + switched.stderr
        refused = ros2(env, 'param', 'set', '/needle_controller', 'controller_type', 'nope')
        assert "Setting parameter failed: unknown controller_type 'nope'" in refused.stderr
        assert 'rucker_smc' in refused.stderr  # the valid names are listed
        time.sleep(1.5)
        tracker = graph_pids('needle_tracker.tracker_node', env)
        assert len(tracker) == 1, tracker
        killed_at = time.monotonic()
        os.kill(tracker[0], signal.SIGKILL)
        output = run.communicate(timeout=60.0)[0]
    finally:
        if run.poll() is None:
            run.send_signal(signal.SIGINT)
            run.wait(30.0)
    assert run.returncode == 3, output[-3000:]
    assert 'needle_tracker' in output and 'exited' in output
    assert time.monotonic() - killed_at < 30.0
    # the dead node's real log tail is printed (its log moved into BAG/report/logs meanwhile)
    assert '(no log)' not in output
    assert 'feedback em, frames every' in output  # a line of the tracker's own log
    codes = json.loads((tmp_path / 'live.json').read_text())['exit_codes']
    assert codes.pop('needle_tracker') == -signal.SIGKILL
    assert set(codes.values()) == {0}, codes  # every other process stopped cleanly on SIGINT
    result = analyze_bag(bag)  # the bag is readable after the death
    types = set(result.controller_types)
    assert {'fallahi_pwm_smc', 'rucker_smc'} <= types
    assert result.switches[-1] >= 1
    # the watchdog: after the last estimate + its timeout, the insertion stage stands still
    with AnyReader([bag]) as reader:
        est = [c for c in reader.connections if c.topic == '/needle/tip_estimate']
        js = [c for c in reader.connections if c.topic == '/needle/joint_states']
        last_est = max(
            reader.deserialize(raw, c.msgtype).header.stamp.sec * 10**9
            + reader.deserialize(raw, c.msgtype).header.stamp.nanosec
            for c, _t, raw in reader.messages(connections=est)
        )
        joints = []
        for c, _t, raw in reader.messages(connections=js):
            m = reader.deserialize(raw, c.msgtype)
            joints.append(
                (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, m.position[0], m.velocity[0])
            )
    timeout_ns = 500_000_000
    after = [j for j in joints if j[0] > last_est + timeout_ns + 100_000_000]
    assert len(after) >= 10, 'the run did not go on long enough after the watchdog tripped'
    assert max(abs(j[2]) for j in after) < 1e-6  # insertion velocity zero
    assert after[-1][1] - after[0][1] < 1e-6  # insertion position stands still
    before = [j for j in joints if j[0] <= last_est]
    assert before[-1][2] > 1e-4  # it was inserting until then


def test_ctrl_c_during_a_run_leaves_a_readable_bag(tmp_path, zenoh_router, ros2, graph_env) -> None:
    env = graph_env(224)
    bag = tmp_path / 'interrupted'
    run = subprocess.Popen(
        [NEEDLE, 'run', str(SCENARIOS / 'short_fallahi.yaml'), '--bag', str(bag), '--no-plots'],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        # wait until the insertion runs (the controller's state is on the wire)
        echo = ros2(
            env,
            'topic',
            'echo',
            '--once',
            '/needle/controller/state',
            'diagnostic_msgs/msg/DiagnosticArray',
            timeout=90.0,
        )
        assert echo.returncode == 0, echo.stderr
        run.send_signal(signal.SIGINT)  # what Ctrl-C in the terminal sends
        output = run.communicate(timeout=60.0)[0]
    finally:
        if run.poll() is None:
            run.kill()
            run.wait(10.0)
    assert run.returncode == 130, output[-3000:]
    codes = json.loads((bag / 'report' / 'run.json').read_text())['exit_codes']
    assert set(codes.values()) == {0}, codes  # every node and the recorder stopped cleanly
    info = ros2(env, 'bag', 'info', str(bag))
    assert info.returncode == 0, info.stderr
    assert '/needle/joint_commands' in info.stdout
    counts = mcap_counts(bag)
    assert counts['/needle/joint_states'] > 0
    with AnyReader([bag]) as reader:
        assert sum(c.msgcount for c in reader.connections) == sum(counts.values())


def test_time_parametrised_path_graph_equals_in_process(tmp_path, zenoh_router, graph_env) -> None:
    """Rucker eq. (24): the path travels as pose stamps (ns) and is rebuilt by the controller;
    the in-process run crosses the same conversions, so the two agree bit for bit."""
    bag = tmp_path / 'helix'
    proc, data = needle_run(graph_env(225), bag, 'short_helix')
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    graph = analyze_bag(bag)
    local = run_scenario(load_scenario(SCENARIOS / 'short_helix.yaml'))
    assert graph.t_s.size == local.t_s.size == 500  # 5 s of 10 ms ticks
    np.testing.assert_array_equal(graph.tip_m, local.tip_m)
    counts = mcap_counts(bag)
    assert counts['/needle/desired_path'] == 1  # the large latched Path (2201 samples), once
    np.testing.assert_array_equal(graph.desired_m, local.desired_m)
    assert data['metrics'] == local.metrics.as_dict()
    # eq. (22) tracks the helix: the tip stays within a millimetre of the moving set point
    assert local.metrics.x.max_mm < 1.0 and local.metrics.y.max_mm < 1.0


def test_lab_realism_graph_equals_in_process(tmp_path, zenoh_router, graph_env) -> None:
    """`--realism lab` through the node graph: every disturbance travels as node parameters
    and is seeded per node stream, so the graph still equals the in-process run bit for bit
    (Rucker's set-up: torsion with friction, backlash, latency, curvature transient and spread,
    the EM coil behind the tip on its own 40 Hz clock with latency and the static error)."""
    bag = tmp_path / 'lab'
    proc, data = needle_run(graph_env(226), bag, 'short_rucker', '--realism', 'lab')
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert data['realism'] == 'lab'
    params = (bag / 'report' / 'params.yaml').read_text()
    assert 'torsion_model: lumped' in params and 'em_rate_hz: 40.0' in params
    graph = analyze_bag(bag)
    local = run_scenario(
        load_scenario(SCENARIOS / 'short_rucker.yaml').with_overrides(realism='lab')
    )
    assert graph.t_s.shape == local.t_s.shape
    np.testing.assert_array_equal(graph.tip_m, local.tip_m)
    np.testing.assert_array_equal(graph.estimate_m, local.estimate_m)
    np.testing.assert_array_equal(graph.rotation_rad, local.rotation_rad)
    counts = mcap_counts(bag)
    ticks = graph.t_s.size
    # the plant publishes the EM coil's true pose every tick; the tracker read it
    assert counts['/needle/em_coil_pose/ground_truth'] >= ticks
    ideal = run_scenario(load_scenario(SCENARIOS / 'short_rucker.yaml'))
    assert not np.array_equal(ideal.tip_m[: ticks // 2], local.tip_m[: ticks // 2])
