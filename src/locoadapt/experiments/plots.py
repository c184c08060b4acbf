"""Figures of the paper, regenerated from our runs (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from locoadapt.control.cpg import cpg_cycle, hz_to_phi  # noqa: E402
from locoadapt.control.network import CPGRBFNetwork  # noqa: E402
from locoadapt.control.rbf import RBFLayer  # noqa: E402
from locoadapt.io import save_figure  # noqa: E402
from locoadapt.robots import get_robot  # noqa: E402
from locoadapt.robots.spec import RobotSpec  # noqa: E402


def joint_label(joint_type: str) -> str:
    """A joint type as the paper writes it (``tc`` -> TC)."""
    return joint_type.upper()


def leg_pattern(base: np.ndarray, robot: RobotSpec, leg: int = 0, n_points: int = 200,
                frequency_hz: float = 0.30) -> np.ndarray:
    """(n_points, J) joint angles (rad, standing pose added) of one leg of ``robot`` over
    one CPG period."""
    rbf = RBFLayer.from_cpg(frequency_hz=frequency_hz)
    net = CPGRBFNetwork(rbf, base, robot.leg_phase)
    cycle = cpg_cycle(float(hz_to_phi(frequency_hz)), n_points)
    out = net(cycle)[:, leg, :]
    return out + robot.standing_pose_rad.reshape(robot.n_legs, robot.n_joint_types)[leg]


def reward_curve(ax, rows: list[dict], label: str = "") -> None:
    """Plot the mean reward per iteration, mean +- std over runs, on ``ax``."""
    runs = sorted({r["run"] for r in rows})
    its = sorted({r["iteration"] for r in rows})
    table = np.full((len(runs), len(its)), np.nan)
    for r in rows:
        table[runs.index(r["run"]), its.index(r["iteration"])] = r["reward_mean"]
    m, s = np.nanmean(table, axis=0), np.nanstd(table, axis=0)
    ax.plot(its, m, label=label or "mean over runs")
    ax.fill_between(its, m - s, m + s, alpha=0.3)
    ax.set_xlabel("iteration")
    ax.set_ylabel("reward")
    ax.grid(alpha=0.3)


def learning_figures(out: Path, rows: list[dict], snapshots: dict, cfg,
                     base_pattern: bool) -> list[Path]:
    """Fig. 2B/E/I (reward per iteration, mean +- std over runs) and, when the base pattern
    was learned (``base_pattern``), Fig. 2C (one leg's motor patterns: converged solid,
    intermediate transparent)."""
    out = Path(out)
    paths = []
    fig, ax = plt.subplots(figsize=(6, 3.5))
    reward_curve(ax, rows)
    ax.set_title(f"PI^BB learning: {cfg.task} ({cfg.runs} runs x {cfg.rollouts} rollouts)")
    fig.tight_layout()
    paths.append(out / "reward.png")
    save_figure(fig, paths[-1])
    plt.close(fig)
    if base_pattern and snapshots:
        robot = get_robot(cfg.robot)
        its = sorted(int(k) for k in snapshots)
        fig, axes = plt.subplots(robot.n_joint_types, 1, figsize=(6, 6), sharex=True)
        phase = np.linspace(0, 1, 200)
        for it in its:
            base = np.asarray(snapshots[str(it)][0]).reshape(-1, robot.n_joint_types)
            pat = leg_pattern(base, robot)
            final = it == its[-1]
            for j, ax in enumerate(axes):
                ax.plot(phase, np.rad2deg(pat[:, j]), color="C0" if final else "C1",
                        alpha=1.0 if final else 0.25, lw=2 if final else 1,
                        label=f"iteration {it}" if final or it == its[0] else None)
        for j, ax in enumerate(axes):
            ax.set_ylabel(f"{joint_label(robot.joint_types[j])} (deg)")
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=7)
        axes[-1].set_xlabel("CPG period (0.30 Hz)")
        axes[0].set_title("Left front leg, run 0: intermediate (faint) vs converged")
        fig.tight_layout()
        paths.append(out / "motor_patterns.png")
        save_figure(fig, paths[-1])
        plt.close(fig)
    return paths


def with_without_figure(path: Path, time_s: np.ndarray, with_: np.ndarray, without: np.ndarray,
                        ylabel: str, title: str) -> Path:
    """Mean +- std over rollouts of one signal with and without a module (Fig. 2F/2J)."""
    fig, ax = plt.subplots(figsize=(6, 3.2))
    for data, label, c in ((without, "without module", "C3"), (with_, "with module", "C0")):
        m, s = data.mean(axis=0), data.std(axis=0)
        ax.plot(time_s, m, color=c, label=label)
        ax.fill_between(time_s, m - s, m + s, color=c, alpha=0.25)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
    return path


def joint_pattern_figure(path: Path, time_s: np.ndarray, with_: np.ndarray, without: np.ndarray,
                         title: str, joint_types: tuple[str, ...]) -> Path:
    """One leg's joint commands with and without a module (Fig. 2G/2K); arrays (T, J) rad,
    J = ``len(joint_types)``."""
    fig, axes = plt.subplots(len(joint_types), 1, figsize=(6, 5.5), sharex=True)
    for j, ax in enumerate(axes):
        ax.plot(time_s, np.rad2deg(without[:, j]), color="C3", label="without module")
        ax.plot(time_s, np.rad2deg(with_[:, j]), color="C0", label="with module")
        ax.set_ylabel(f"{joint_label(joint_types[j])} (deg)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
    return path
