"""Comparison plots in the spirit of the paper's Figs. 4-6 (PNG, written headlessly)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fall_diagram.metrics import FILTER_WINDOW_S, gear_torque_log, moving_average  # noqa: E402

RIGHT_LEG_PITCH = ("R_HIP_P", "R_KNEE_P", "R_ANKLE_P")
COLORS = {"stiff": "tab:red", "oneshot": "tab:orange", "zero": "tab:gray", "adaptive": "tab:blue"}


def _color(method: str) -> str:
    return COLORS.get(method, None)


def _impact_line(ax, runs) -> None:
    times = [r.metrics.get("impact_time_s") for r in runs.values()]
    times = [t for t in times if t is not None]
    if times:
        ax.axvline(min(times), color="k", ls="--", lw=0.8)


def plot_imu(runs: dict, path: Path) -> None:
    """Fig. 6a: waist IMU z acceleration (per sample and 10 ms average) for each method."""
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for method, r in runs.items():
        t, a = r.logs["t"], r.logs["imu"][:, 2]
        dt = float(np.median(np.diff(t)))
        axes[0].plot(t, a, color=_color(method), lw=0.8, label=method)
        a_f = moving_average(a, max(1, int(round(FILTER_WINDOW_S / dt))))
        axes[1].plot(t, a_f, color=_color(method), lw=1.2, label=method)
    axes[0].set_ylabel("IMU a_z (m/s$^2$), per sample")
    axes[1].set_ylabel(f"IMU a_z (m/s$^2$), {FILTER_WINDOW_S * 1e3:.0f} ms average")
    axes[1].set_xlabel("time (s)")
    for ax in axes:
        _impact_line(ax, runs)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right")
    fig.suptitle("Waist IMU z acceleration (cf. paper Fig. 6a)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_knee(runs: dict, path: Path, joint: str = "R_KNEE_P") -> None:
    """Fig. 6b: right knee angle with its limit for each method."""
    fig, ax = plt.subplots(figsize=(8, 4))
    upper = None
    for method, r in runs.items():
        robot = r.fall.robot
        i = robot.motor(joint)
        q = r.logs["state"][:, robot.q_index[i]]
        ax.plot(r.logs["t"], q, color=_color(method), label=method)
        upper = robot.upper[i]
    if upper is not None:
        ax.axhline(upper, color="k", ls=":", label=f"{joint} limit ({upper:.3f} rad)")
    _impact_line(ax, runs)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"{joint} (rad)")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title("Right knee position (cf. paper Fig. 6b)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _torque_panels(runs: dict, path: Path, joints, series, ylabel: str, title: str,
                   xlim=None) -> None:
    """One panel per joint: `series(run, motor index)` -> (t, torque) for every method, and
    the motor's torque limit dashed."""
    fig, axes = plt.subplots(len(joints), 1, figsize=(8, 2.6 * len(joints)), sharex=True)
    for ax, joint in zip(np.atleast_1d(axes), joints):
        for method, r in runs.items():
            i = r.fall.robot.motor(joint)
            ax.plot(*series(r, i), color=_color(method), lw=0.9, label=method)
            lim = r.fall.robot.effort_limit[i]
        ax.axhline(lim, color="k", ls="--", lw=0.8)
        ax.axhline(-lim, color="k", ls="--", lw=0.8)
        if xlim is not None:
            ax.set_xlim(*xlim)
        _impact_line(ax, runs)
        ax.set_ylabel(ylabel.format(joint=joint))
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(loc="upper right", ncol=4)
    np.atleast_1d(axes)[-1].set_xlabel("time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_torques(runs: dict, path: Path, joints=RIGHT_LEG_PITCH) -> None:
    """Fig. 4: right-leg pitch torques (applied, i.e. after saturation) with their limits."""
    def applied(r, i):
        return r.logs["t"], r.logs["actuation"][:, r.fall.robot.actuator_index[i]]

    _torque_panels(runs, path, joints, applied, "{joint} (N m)",
                   "Right-leg pitch torques and limits (cf. paper Fig. 4)")


def plot_gains(runs: dict, path: Path, joints=RIGHT_LEG_PITCH) -> None:
    """Fig. 5: stiffness K and damping B of the right-leg pitch joints."""
    fig, axes = plt.subplots(2, len(joints), figsize=(4 * len(joints), 6), sharex=True)
    for col, joint in enumerate(joints):
        for method, r in runs.items():
            robot = r.fall.robot
            i = robot.motor(joint)
            axes[0, col].plot(r.logs["t"], r.logs["kp"][:, i], color=_color(method), label=method)
            axes[1, col].plot(r.logs["t"], r.logs["kd"][:, i], color=_color(method), label=method)
        axes[0, col].set_title(joint)
        axes[0, col].set_yscale("symlog", linthresh=10.0)
        axes[1, col].set_yscale("symlog", linthresh=1.0)
        axes[1, col].set_xlabel("time (s)")
        for ax in axes[:, col]:
            _impact_line(ax, runs)
            ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("K (N m/rad)")
    axes[1, 0].set_ylabel("B (N m s/rad)")
    axes[0, -1].legend(loc="upper right")
    fig.suptitle("PD gains of the right-leg pitch joints (cf. paper Fig. 5)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _first_impact(runs: dict) -> float | None:
    times = [r.metrics.get("impact_time_s") for r in runs.values()]
    times = [t for t in times if t is not None]
    return min(times) if times else None


def plot_gear_torques(runs: dict, path: Path, joints=RIGHT_LEG_PITCH,
                      window_s: float = 0.15) -> None:
    """Torque through the gears of the right-leg pitch joints (tau_m - I_r qdd with rigid
    drives, the gear spring's with series-elastic ones), over the first `window_s` after the first impact, with the motor's
    torque limit: at touchdown the rotor's deceleration goes through the gear whatever the
    gains (docs/campaigns.md, "Damage metrics")."""
    def gear(r, i):
        t, tau = gear_torque_log(r.fall, r.logs, float(np.median(np.diff(r.logs["t"]))))
        return t, tau[:, i]

    t0 = _first_impact(runs)
    _torque_panels(runs, path, joints, gear, "{joint} gear (N m)",
                   "Gear torque of the right-leg pitch joints, motor limit dashed",
                   xlim=None if t0 is None else (t0 - 0.01, t0 + window_s))


def plot_contact_forces(runs: dict, path: Path, window_s: float = 0.15) -> None:
    """Normal contact force of each robot body that touched, every method: one panel per
    body, from 10 ms before its first contact in any run to `window_s` after."""
    first = next(iter(runs.values()))
    names = first.fall.robot.contact_force_names
    starts = {}
    for k in range(len(names)):
        t_k = [r.logs["t"][np.argmax(r.logs["contact_forces"][:, k] > 0)]
               for r in runs.values() if r.logs["contact_forces"][:, k].max() > 0]
        if t_k:
            starts[k] = min(t_k)
    starts = starts or {0: 0.0}
    fig, axes = plt.subplots(len(starts), 1, figsize=(8, 2.2 * len(starts)))
    for ax, (k, t_k) in zip(np.atleast_1d(axes), starts.items()):
        for method, r in runs.items():
            t = r.logs["t"]
            w = (t >= t_k - 0.01) & (t <= t_k + window_s)
            ax.plot(t[w], r.logs["contact_forces"][w, k], color=_color(method), lw=0.9,
                    label=method)
        ax.set_ylabel(f"{names[k]} (N)")
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(loc="upper right", ncol=4)
    np.atleast_1d(axes)[-1].set_xlabel("time (s)")
    fig.suptitle("Contact force of each body, from its first contact")
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_all(runs: dict, out_dir: Path) -> list[Path]:
    paths = [
        out_dir / "imu_accel_z.png",
        out_dir / "right_knee.png",
        out_dir / "right_leg_torques.png",
        out_dir / "right_leg_gains.png",
        out_dir / "right_leg_gear_torques.png",
        out_dir / "contact_forces.png",
    ]
    plot_imu(runs, paths[0])
    plot_knee(runs, paths[1])
    plot_torques(runs, paths[2])
    plot_gains(runs, paths[3])
    plot_gear_torques(runs, paths[4])
    plot_contact_forces(runs, paths[5])
    return paths
