"""ros2 launch needle_bringup needle.launch.py scenario:=fallahi_case1

The node graph of a scenario as `needle run` starts it, minus the orchestration and the
analysis: the five nodes (only those the scenario lists), each with the scenario's file as its
--params-file and use_sim_time, and `ros2 bag record -s mcap -a --use-sim-time` with the
graph's QoS override file (needle_plant.topics.recorder_qos_overrides). As in `needle run`, the
plant waits (autostart false) until `start_when_ready` sees every node and the recorder matched
on every topic and calls /needle_plant/start: a lockstep tick 0 that reaches no one would stall
the graph (`autostart:=true` lets the plant start as soon as the controller is up instead).
The run goes on until Ctrl-C (the plant stops stepping at its depth_end_m / duration_s).
Afterwards: `needle analyze BAG`.

Arguments: scenario (a shipped name or a .yaml path; default fallahi_case1), bag (output
folder; default bags/<scenario>_<YYYYmmdd-HHMMSS>), record (true), autostart (false),
foxglove (false: the live view node on foxglove_port, 8765, loopback), rviz (false: rviz2 with
needle_bringup/rviz/needle.rviz).

`node_specs` is plain Python (no launch import), so a test checks the nodes, executables and
params files against every shipped scenario on machines without ROS 2.
"""

from __future__ import annotations

import time
from pathlib import Path

#: node name -> (package, console script): the ament_python executables of each package
EXECUTABLES = {
    'needle_plant': ('needle_plant', 'plant_node'),
    'needle_imager': ('needle_tracker', 'imager_node'),
    'needle_tracker': ('needle_tracker', 'tracker_node'),
    'needle_planner': ('needle_planner', 'planner_node'),
    'needle_controller': ('needle_controller', 'controller_node'),
}
DEFAULT_SCENARIO = 'fallahi_case1'


def scenario_file(name_or_path: str) -> Path:
    """The params file of a scenario: a path as given, or the shipped file of that name."""
    from needle_bringup.scenario import load_scenario

    scenario = load_scenario(name_or_path)  # validates the name (lists the shipped ones)
    return Path(scenario.source).resolve()


def node_specs(name_or_path: str) -> list[dict]:
    """package, executable, name and parameters of each node of the scenario, in its order."""
    from needle_bringup.scenario import load_scenario

    scenario = load_scenario(name_or_path)
    scenario.validate()  # a bad scenario fails here, before anything starts (as needle run)
    params_file = str(Path(scenario.source).resolve())
    specs = []
    for node in scenario.nodes:
        package, executable = EXECUTABLES[node]
        specs.append(
            {
                'package': package,
                'executable': executable,
                'name': node,
                'parameters': [params_file, {'use_sim_time': True}],
            }
        )
    return specs


def recorder_command(bag: str, qos_file: str) -> list[str]:
    """The recorder, as `needle run` starts it."""
    from needle_bringup.recorder import record_arguments

    return ['ros2', *record_arguments(bag, qos_file)]


def _launch_setup(context, *args, **kwargs):
    import tempfile

    import yaml
    from launch.actions import ExecuteProcess
    from launch_ros.actions import Node

    from needle_plant.topics import recorder_qos_overrides

    def arg(name: str) -> str:
        return context.launch_configurations[name]

    def flag(name: str) -> bool:
        return arg(name).strip().lower() in ('true', '1', 'yes', 'on')

    scenario = arg('scenario')
    autostart = flag('autostart')
    actions = []
    for spec in node_specs(scenario):
        params = list(spec['parameters'])
        if spec['name'] == 'needle_plant':
            params.append({'autostart': autostart})
        actions.append(
            Node(
                package=spec['package'],
                executable=spec['executable'],
                name=spec['name'],
                parameters=params,
                output='screen',
            )
        )
    if flag('record'):
        bag = arg('bag') or str(
            Path('bags') / f'{Path(scenario).stem}_{time.strftime("%Y%m%d-%H%M%S")}'
        )
        with tempfile.NamedTemporaryFile(
            'w', prefix='needle_recorder_qos_', suffix='.yaml', delete=False
        ) as qos:
            yaml.safe_dump(recorder_qos_overrides(), qos, sort_keys=False)
        actions.append(
            ExecuteProcess(cmd=recorder_command(bag, qos.name), output='screen', name='recorder')
        )
    if not autostart:
        from launch_ros.substitutions import ExecutableInPackage

        starter = ExecutableInPackage(package='needle_bringup', executable='start_when_ready')
        cmd = [starter, scenario] + ([] if flag('record') else ['--no-recorder'])
        actions.append(ExecuteProcess(cmd=cmd, output='screen', name='start_when_ready'))
    if flag('foxglove'):
        actions.append(
            Node(
                package='needle_bringup',
                executable='foxglove_node',
                name='needle_foxglove',
                parameters=[{'port': int(arg('foxglove_port')), 'host': arg('foxglove_host')}],
                prefix='nice -n 10',  # below the graph's priority, as needle run starts it
                output='screen',
            )
        )
    if flag('rviz'):
        from ament_index_python.packages import get_package_share_directory

        config = Path(get_package_share_directory('needle_bringup')) / 'rviz' / 'needle.rviz'
        actions.append(
            Node(
                package='rviz2',
                executable='rviz2',
                name='rviz2',
                arguments=['-d', str(config)],
                parameters=[{'use_sim_time': True}],
            )
        )
    return actions


def generate_launch_description():
    from launch.actions import DeclareLaunchArgument, OpaqueFunction

    from launch import LaunchDescription

    return LaunchDescription(
        [
            DeclareLaunchArgument(
                'scenario',
                default_value=DEFAULT_SCENARIO,
                description='shipped scenario name (needle scenarios) or path of a .yaml',
            ),
            DeclareLaunchArgument(
                'bag', default_value='', description='bag folder (default bags/<scenario>_<stamp>)'
            ),
            DeclareLaunchArgument('record', default_value='true', description='record a bag'),
            DeclareLaunchArgument(
                'autostart',
                default_value='false',
                description='true: the plant starts once the controller is up, without waiting '
                'for the rest of the graph (default: start_when_ready starts it)',
            ),
            DeclareLaunchArgument(
                'foxglove', default_value='false', description='start the Foxglove live view'
            ),
            DeclareLaunchArgument('foxglove_port', default_value='8765'),
            DeclareLaunchArgument(
                'foxglove_host',
                default_value='127.0.0.1',
                description='live view address (default: this machine only)',
            ),
            DeclareLaunchArgument('rviz', default_value='false', description='start rviz2'),
            OpaqueFunction(function=_launch_setup),
        ]
    )
