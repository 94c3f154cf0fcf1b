"""Run the benchmarks and print their figures (never pass/fail): `make bench`.

The bag recorder's memory figure needs a 10-minute recording, so it runs on its own:
`.venv/bin/python bench/bench_bag.py` (defaults: 60 s throughput run, 600 s memory run).
Here it runs with the memory run skipped.
"""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

HERE = Path(__file__).parent
BENCHES = [
    ('bench_core.py', []),
    ('bench_studies.py', []),
    ('bench_rclpy_zenoh.py', []),
    ('bench_cli_hz.py', []),
    ('bench_bag.py', ['--skip-rss']),
]

if __name__ == '__main__':
    for name, extra in BENCHES:
        print(f'== {name} {" ".join(extra)}', flush=True)
        sys.argv = [str(HERE / name), *extra]
        runpy.run_path(str(HERE / name), run_name='__main__')
