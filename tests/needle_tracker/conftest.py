"""Process-test fixtures for the tracker nodes: those of tests/rclpy_zenoh/conftest.py.

Loaded by path (the test tree has no packages; pytest runs with --import-mode=importlib).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

_PATH = Path(__file__).resolve().parents[1] / 'rclpy_zenoh' / 'conftest.py'
_SPEC = importlib.util.spec_from_file_location('_needle_tracker_rclpy_zenoh_conftest', _PATH)
_MOD = importlib.util.module_from_spec(_SPEC)
sys.modules[_SPEC.name] = _MOD  # dataclasses look their module up there
_SPEC.loader.exec_module(_MOD)

zenoh_router = _MOD.zenoh_router
ros_env = _MOD.ros_env
spawn = _MOD.spawn
read_line = _MOD.read_line
wait_line = _MOD.wait_line

FIXTURES_DIR = Path(__file__).resolve().parent / 'fixtures'
