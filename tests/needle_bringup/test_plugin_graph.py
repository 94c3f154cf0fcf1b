"""The example plug-in law in the node graph: `needle run` (one process per node, recorded),
switched to with `ros2 param set /needle_controller controller_type pd_spin` while running."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from needle_bringup.analysis import analyze_bag

HERE = Path(__file__).resolve().parent
NEEDLE = str(Path(sys.executable).with_name('needle'))


def test_graph_switches_to_the_plugin_law(tmp_path, zenoh_router, ros2, graph_env) -> None:
    env = graph_env(219)
    bag = tmp_path / 'plugin'
    run = subprocess.Popen(
        [
            NEEDLE,
            'run',
            str(HERE / 'scenarios' / 'plugin_switch.yaml'),
            '--bag',
            str(bag),
            '--no-plots',
            '--json',
            str(tmp_path / 'run.json'),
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
            timeout=120.0,
        )
        assert 'fallahi_pwm_smc' in echo.stdout, echo.stdout + echo.stderr
        switched = ros2(env, 'param', 'set', '/needle_controller', 'controller_type', 'pd_spin')
        assert switched.stdout == 'Set parameter successful\n', switched.stderr
        output = run.communicate(timeout=240.0)[0]
    finally:
        if run.poll() is None:
            run.terminate()
            run.wait(60.0)
    assert run.returncode == 0, output[-3000:]
    data = json.loads((tmp_path / 'run.json').read_text())
    assert data['end_reason'] == 'depth reached', data
    result = analyze_bag(bag)
    assert {'fallahi_pwm_smc', 'pd_spin'} <= set(result.controller_types)
    assert result.controller_types[-1] == 'pd_spin'
    assert result.switches[-1] == 1
