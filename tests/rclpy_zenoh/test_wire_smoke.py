"""Smoke test of the shared fixtures: two raw zenoh peers exchange a sample via the router."""

from __future__ import annotations

import os

from rclpy_zenoh.session import session_config


def test_two_processes_exchange_a_sample_through_the_fixture_router(
    ros_env, spawn, fixture_script, read_line
):
    key = f'{ros_env["ROS_DOMAIN_ID"]}/wire_smoke/chatter'
    sub = spawn([fixture_script('wire_raw_peer.py'), 'sub', key], env=ros_env)
    assert read_line(sub) == 'READY'
    spawn([fixture_script('wire_raw_peer.py'), 'pub', key, 'cafe01', 'beef'], env=ros_env)
    assert read_line(sub) == 'GOT cafe01 beef'
    assert sub.wait(timeout=10) == 0


def test_ros_env_points_sessions_at_the_private_router(ros_env, zenoh_router):
    assert os.environ['ROS_DOMAIN_ID'] == ros_env['ROS_DOMAIN_ID']
    assert 1 <= int(ros_env['ROS_DOMAIN_ID']) <= 232
    assert zenoh_router.endpoint in ros_env['ZENOH_CONFIG_OVERRIDE']
    assert zenoh_router.endpoint in session_config().get_json('connect/endpoints')
    assert zenoh_router.process.poll() is None
