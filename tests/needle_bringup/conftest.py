"""Process-test fixtures: reuse tests/rclpy_zenoh/conftest.py (private router, ros_env, spawn).

Loaded by path because the tests run with --import-mode=importlib (``tests`` is no package).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

_PATH = Path(__file__).resolve().parents[1] / 'rclpy_zenoh' / 'conftest.py'
_NAME = f'_rclpy_zenoh_fixtures_{__name__.replace(".", "_")}'
_spec = importlib.util.spec_from_file_location(_NAME, _PATH)
_fixtures = importlib.util.module_from_spec(_spec)
sys.modules[_NAME] = _fixtures  # dataclasses look their module up there
_spec.loader.exec_module(_fixtures)

zenoh_router = _fixtures.zenoh_router
ros_env = _fixtures.ros_env
spawn = _fixtures.spawn
wait_line = _fixtures.wait_line
read_line = _fixtures.read_line
ctx = _fixtures.ctx
