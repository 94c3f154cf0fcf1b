"""Run every benchmark and print its figures (never pass/fail): `make bench`."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

HERE = Path(__file__).parent
BENCHES = ['bench_core.py', 'bench_studies.py']

if __name__ == '__main__':
    for name in BENCHES:
        print(f'== {name}', flush=True)
        sys.argv = [str(HERE / name)]
        runpy.run_path(str(HERE / name), run_name='__main__')
