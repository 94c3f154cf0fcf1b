"""Process-test fixtures for needle_controller: the rclpy_zenoh test fixtures, reused.

tests/ is not a package and pytest runs with --import-mode=importlib, so the
rclpy_zenoh conftest is loaded by path and its fixtures re-exported here.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

_PATH = Path(__file__).resolve().parents[1] / 'rclpy_zenoh' / 'conftest.py'
_spec = importlib.util.spec_from_file_location('_needle_controller_zenoh_conftest', _PATH)
_zenoh = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = _zenoh  # dataclasses look their module up there
_spec.loader.exec_module(_zenoh)

zenoh_router = _zenoh.zenoh_router
ros_env = _zenoh.ros_env
spawn = _zenoh.spawn
read_line = _zenoh.read_line
wait_line = _zenoh.wait_line

FIXTURES = Path(__file__).resolve().parent / 'fixtures'
