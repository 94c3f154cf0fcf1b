"""PNG plots of one run (a bag analysis or an in-process result), matplotlib Agg.

- deflection.png: lateral x and y vs depth, true tip, desired path and estimate;
- path3d.png: the 3D tip path with the desired path (and target);
- modes.png: the controller's mode and gamma* (Fallahi) or sigma (Rucker) vs time;
- error.png: tracking error norm |p - p_d| vs depth.
Millimetres on the axes (for people); the records are SI.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ['write_plots']


def _plt():
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


def write_plots(result: Any, folder: str | Path) -> list[Path]:
    """Write the four PNGs of `result` (fields t_s, tip_m, desired_m, estimate_m, modes,
    states, as simulate.TickRecords) into `folder`; returns their paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    plt = _plt()
    tip = np.asarray(result.tip_m) * 1e3
    des = np.asarray(result.desired_m) * 1e3
    est = np.asarray(result.estimate_m) * 1e3
    t = np.asarray(result.t_s)
    title = str(getattr(result, 'bag', '') and Path(result.bag).name)
    paths = []

    fig, axes = plt.subplots(2, 1, figsize=(7.5, 6.0), sharex=True)
    for ax, i, label in zip(axes, (0, 1), ('x (out of plane)', 'y (in plane)'), strict=True):
        ax.plot(tip[:, 2], tip[:, i], lw=1.2, label='tip (truth)')
        ax.plot(tip[:, 2], des[:, i], 'k--', lw=1.0, label='desired')
        if np.any(np.isfinite(est)):
            ax.plot(tip[:, 2], est[:, i], lw=0.8, alpha=0.8, label='estimate')
        ax.set_ylabel(f'{label} [mm]')
        ax.grid(alpha=0.3)
    axes[0].legend(loc='best', fontsize=8)
    axes[-1].set_xlabel('depth z [mm]')
    fig.suptitle(f'{title} lateral deflection vs depth')
    fig.tight_layout()
    paths.append(_save(fig, folder / 'deflection.png', plt))

    fig = plt.figure(figsize=(6.5, 5.5))
    ax = fig.add_subplot(projection='3d')
    ax.plot(tip[:, 0], tip[:, 1], tip[:, 2], lw=1.2, label='tip (truth)')
    ax.plot(des[:, 0], des[:, 1], des[:, 2], 'k--', lw=0.8, label='desired')
    if getattr(result, 'target_m', None) is not None:
        ax.scatter(*(np.asarray(result.target_m) * 1e3), color='r', s=25, label='target')
    ax.set_xlabel('x [mm]')
    ax.set_ylabel('y [mm]')
    ax.set_zlabel('z [mm]')
    ax.legend(fontsize=8)
    ax.set_title(f'{title} 3D path')
    paths.append(_save(fig, folder / 'path3d.png', plt))

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 5.5), sharex=True)
    modes = np.asarray(result.modes, dtype=float)
    if np.any(np.isfinite(modes)):
        a1.step(t, modes, where='post', lw=0.8)
        a1.set_ylabel('mode')
    else:
        a1.text(0.5, 0.5, 'no mode (law without PWM modes)', ha='center', transform=a1.transAxes)
    a1.grid(alpha=0.3)
    key, label = _angle_key(result.states)
    if key is not None:
        a2.plot(t, np.degrees([s.get(key, np.nan) for s in result.states]), lw=0.8)
        a2.set_ylabel(f'{label} [deg]')
    a2.set_xlabel('time [s]')
    a2.grid(alpha=0.3)
    fig.suptitle(f'{title} controller')
    fig.tight_layout()
    paths.append(_save(fig, folder / 'modes.png', plt))

    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    ax.plot(tip[:, 2], np.linalg.norm(tip - des, axis=1), lw=1.0)
    ax.set_xlabel('depth z [mm]')
    ax.set_ylabel('|p - p_d| [mm]')
    ax.grid(alpha=0.3)
    ax.set_title(f'{title} error norm vs depth')
    fig.tight_layout()
    paths.append(_save(fig, folder / 'error.png', plt))
    return paths


def _angle_key(states: list[dict[str, float]]) -> tuple[str | None, str]:
    for key, label in (('gamma_star_rad', 'gamma*'), ('sigma_rad', 'sigma')):
        if any(key in s for s in states):
            return key, label
    return None, ''


def _save(fig, path: Path, plt) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
