"""Wall time of the paper-sized studies: rucker-bound (1000 cases), fallahi-table2 (27 trials)."""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

STUDIES = [
    ('rucker-bound', ['--cases', '1000'], 10.0),
    ('fallahi-table2', ['--trials', '9'], 30.0),
]


def main() -> None:
    needle = Path(sys.executable).with_name('needle')
    with tempfile.TemporaryDirectory() as tmp:
        for name, extra, goal in STUDIES:
            cmd = [
                str(needle),
                'study',
                name,
                *extra,
                '--no-plots',
                '--json',
                str(Path(tmp) / f'{name}.json'),
            ]
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            wall = time.perf_counter() - t0
            print(
                f'{name:16s} {" ".join(extra):14s} {wall:6.2f} s wall '
                f'(goal {goal:.0f} s: {wall / goal:.2f} of it)',
                flush=True,
            )


if __name__ == '__main__':
    main()
