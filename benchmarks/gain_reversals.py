"""What the adaptive gains' direction reversals follow: the torque the QP asks, or contacts.

    fall-diagram sweep CAMPAIGN.yaml --workers 2 --keep-logs --out DIR
    python benchmarks/gain_reversals.py DIR [--families pushes,walls,tables] [--near 0.02]

For every adaptive run of DIR with a `log.npz`, over each selected joint's window (the
one of the `gain_*` metrics: `fall_diagram.metrics.selected_gain_windows`), counts per
second the direction reversals of K, of B and of the joint's commanded torque
(`tau_unclipped` at the QP's ticks, changes below 1 % of the effort limit ignored, as for
the gains), and the contact changes (the set of the robot's bodies touching anything,
impact bodies, guard bodies and the rest, with the impact force threshold); and the
fraction of the gain reversals that come within `--near` s after a contact change; and,
from the same fall's stiff run over the same joints and times, its commanded torque's
reversals and its contact changes; the joint's velocity reversals in both runs (its own
motion), and the share of the gain reversals at a tick where the set of gains at a bound
changes (or at the next), against that share by chance; the sign changes of B's regressor
(the velocity error, -v after the impact) from tick to tick, and the share of B's turns at
one (Fig. 5's rule: B >= 0 falls when the velocity turns). Then the gains' reversals
counted with hysteresis: a turn after a swing of at least 1, 5, 10 or 25 % of the gain's
bound (the metric ignores single steps below 1 %, which is not the same thing: many small
steps in a row count).
Medians over the joints of a run, then over the runs of a family (the metrics' way).
Not a test; the numbers are in docs/reproduction.md, "Gain reversals in the pushes".
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fall_diagram.diagram import MakeFallDiagram  # noqa: E402
from fall_diagram.metrics import (  # noqa: E402
    GAIN_CHANGE_TOLERANCE,
    reversal_indices,
    selected_gain_windows,
)
from fall_diagram.scenario import load_scenario  # noqa: E402

VELOCITY_STEP = 0.05  # rad/s per plant step: smaller velocity steps are not a turn
SWINGS = (0.01, 0.05, 0.10, 0.25)  # least swing between two turns, fraction of the bound


def swing_reversals(values: np.ndarray, swing: float) -> int:
    """Turns of a sequence whose swings (from one extreme to the next) are at least `swing`
    (a zig-zag count with hysteresis): a gain drifting in many small steps and then going
    back by more than `swing` turns once."""
    count, direction, extreme = 0, 0, float(values[0]) if len(values) else 0.0
    for v in values[1:]:
        v = float(v)
        if direction >= 0 and v > extreme:
            extreme, direction = v, (1 if direction or v - values[0] >= swing else 0)
        elif direction <= 0 and v < extreme:
            extreme, direction = v, (-1 if direction or values[0] - v >= swing else 0)
        elif direction > 0 and extreme - v >= swing:
            count, direction, extreme = count + 1, -1, v
        elif direction < 0 and v - extreme >= swing:
            count, direction, extreme = count + 1, 1, v
    return count


def run_stats(run: Path, near: float) -> dict | None:
    info = json.loads((run / "run.json").read_text())
    m = json.loads((run / "metrics.json").read_text())
    fall = MakeFallDiagram(load_scenario(run / "scenario.yaml"), method=info["method"])
    with np.load(run / "log.npz") as z:
        logs = {k: z[k] for k in z.files}
    t, kp, kd, tau = logs["t"], logs["kp"], logs["kd"], logs["tau_unclipped"]
    touching = logs["contact_forces"] > fall.scenario.controller.impact_force_threshold
    gains, limit = fall.gains, fall.robot.effort_limit
    # the same fall with stiff gains, over the same joints and times: what the contacts
    # and the commanded torque do without the gain QP
    stiff_run = run.parent / (run.name.rsplit("-", 1)[0] + "-stiff")
    stiff = None
    if (stiff_run / "log.npz").exists():
        with np.load(stiff_run / "log.npz") as z:
            stiff = {k: z[k] for k in ("t", "tau_unclipped", "contact_forces", "state")}
        stiff["touching"] = (stiff["contact_forces"]
                             > fall.scenario.controller.impact_force_threshold)
    per_joint = []
    for j, rows, _bodies, _end in selected_gain_windows(fall, logs, m):
        duration = t[rows[-1]] - t[rows[0]]
        if duration <= 0:
            continue
        k_turns = reversal_indices(kp[rows, j], GAIN_CHANGE_TOLERANCE * gains.k_max[j])
        b_turns = reversal_indices(kd[rows, j], GAIN_CHANGE_TOLERANCE * gains.b_max[j])
        tau_turns = reversal_indices(tau[rows, j], GAIN_CHANGE_TOLERANCE * limit[j])
        # the joint's own motion: turns of its velocity at the plant steps (steps above
        # VELOCITY_STEP, i.e. accelerations above VELOCITY_STEP / plant step)
        v_col = fall.robot.plant.num_positions() + int(fall.robot.v_index[j])
        in_window = (t >= t[rows[0]]) & (t <= t[rows[-1]])
        v_turns = len(reversal_indices(logs["state"][in_window, v_col], VELOCITY_STEP))
        # contact changes at the plant steps of the window
        steps = np.flatnonzero((t >= t[rows[0]]) & (t <= t[rows[-1]]))
        changed = steps[1:][np.any(touching[steps[1:]] != touching[steps[:-1]], axis=1)]
        change_t = t[changed]
        turns_t = t[rows[np.concatenate([k_turns, b_turns])]]
        after = [np.any((tt - change_t >= -1e-9) & (tt - change_t <= near)) for tt in turns_t]
        s_tau, s_contacts, s_v = np.nan, np.nan, np.nan
        if stiff is not None:
            ts = stiff["t"]
            # the stiff run's samples at the adaptive run's tick times, and its plant steps
            at = np.clip(np.searchsorted(ts, t[rows]), 0, len(ts) - 1)
            s_tau = len(reversal_indices(stiff["tau_unclipped"][at, j],
                                         GAIN_CHANGE_TOLERANCE * limit[j])) / duration
            win = np.flatnonzero((ts >= t[rows[0]]) & (ts <= t[rows[-1]]))
            tw = stiff["touching"][win]
            s_contacts = np.count_nonzero(np.any(tw[1:] != tw[:-1], axis=1)) / duration
            s_v = len(reversal_indices(stiff["state"][win, v_col], VELOCITY_STEP)) / duration
        # the gains at a bound (K at 0 or K_max, B at 0 or B_max) at each tick, and the
        # turns at a tick where that set changes, or at the next
        tk, tb = 1e-6 * gains.k_max[j], 1e-6 * gains.b_max[j]
        K, B = kp[rows, j], kd[rows, j]
        bounds = np.stack([K < tk, K > gains.k_max[j] - tk, B < tb, B > gains.b_max[j] - tb], 1)
        switch = np.concatenate([[False], np.any(bounds[1:] != bounds[:-1], axis=1), [False]])
        gain_turns = np.concatenate([k_turns, b_turns])
        at_switch = (float(np.mean(switch[gain_turns] | switch[gain_turns + 1]))
                     if len(gain_turns) else np.nan)
        p_switch = float(np.mean(switch[1:-1]))
        # the sign of B's regressor, the velocity error edot = v_ref - v = -v after the
        # impact: B >= 0 cannot push against a turned velocity, so a B carrying torque
        # must fall when edot changes sign (the paper's Fig. 5); B's turns at a tick where
        # that sign changes (or at the next), against that share by chance
        v_ticks = logs["state"][rows, v_col]
        flip = np.concatenate([[False], v_ticks[1:] * v_ticks[:-1] < 0.0, [False]])
        b_at_flip = (float(np.mean(flip[b_turns] | flip[b_turns + 1]))
                     if len(b_turns) else np.nan)
        p_flip = float(np.mean(flip[1:-1]))
        swings = [swing_reversals(kp[rows, j], h * gains.k_max[j]) / duration for h in SWINGS]
        swings += [swing_reversals(kd[rows, j], h * gains.b_max[j]) / duration for h in SWINGS]
        per_joint.append((len(k_turns) / duration, len(b_turns) / duration,
                          len(tau_turns) / duration, len(changed) / duration,
                          float(np.mean(after)) if after else np.nan, duration,
                          s_tau, s_contacts, *swings, v_turns / duration, s_v,
                          at_switch, 1.0 - (1.0 - p_switch) ** 2,
                          np.count_nonzero(flip) / duration, b_at_flip,
                          1.0 - (1.0 - p_flip) ** 2))
    if not per_joint:
        return None
    a = np.array(per_joint)
    return {"K": np.median(a[:, 0]), "B": np.median(a[:, 1]), "tau": np.median(a[:, 2]),
            "contacts": np.median(a[:, 3]), "near": np.nanmedian(a[:, 4]),
            "window": np.median(a[:, 5]), "stiff_tau": np.nanmedian(a[:, 6]),
            "stiff_contacts": np.nanmedian(a[:, 7]),
            **{f"K{h}": np.median(a[:, 8 + i]) for i, h in enumerate(SWINGS)},
            **{f"B{h}": np.median(a[:, 8 + len(SWINGS) + i]) for i, h in enumerate(SWINGS)},
            "v": np.median(a[:, -7]), "stiff_v": np.nanmedian(a[:, -6]),
            "at_switch": np.nanmedian(a[:, -5]), "switch_chance": np.nanmedian(a[:, -4]),
            "edot_flips": np.median(a[:, -3]), "b_at_flip": np.nanmedian(a[:, -2]),
            "flip_chance": np.nanmedian(a[:, -1])}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("campaign_dir", type=Path)
    p.add_argument("--families", default="pushes,walls,tables")
    p.add_argument("--near", type=float, default=0.02,
                   help="a reversal this soon (s) after a contact change counts as near it")
    args = p.parse_args()
    print("| family | runs | K reversals / s | B reversals / s | commanded torque reversals / s "
          "| contact changes / s | gain reversals within "
          f"{args.near * 1000:.0f} ms after a contact change | window (s) "
          "| stiff, same fall, joints and times: torque reversals / s | contact changes / s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    swing_rows, motion_rows = [], []
    for family in args.families.split(","):
        stats = [s for r in sorted((args.campaign_dir / "runs").glob(f"{family}-*-adaptive"))
                 if (r / "log.npz").exists() and (s := run_stats(r, args.near)) is not None]
        if not stats:
            continue
        med = {k: float(np.nanmedian([s[k] for s in stats])) for k in stats[0]}
        print(f"| {family} | {len(stats)} | {med['K']:.1f} | {med['B']:.1f} | {med['tau']:.1f} "
              f"| {med['contacts']:.1f} | {med['near'] * 100:.0f} % | {med['window']:.2f} "
              f"| {med['stiff_tau']:.1f} | {med['stiff_contacts']:.1f} |")
        motion_rows.append(f"- {family}: {med['v']:.1f} / {med['stiff_v']:.1f}; gain turns at "
                           f"a change of the gains at a bound (that tick or the next) "
                           f"{med['at_switch'] * 100:.0f} % (by chance "
                           f"{med['switch_chance'] * 100:.0f} %); the velocity's sign "
                           f"changes from tick to tick {med['edot_flips']:.1f} times per "
                           f"second, and {med['b_at_flip'] * 100:.0f} % of B's turns come at "
                           f"such a change, that tick or the next (by chance "
                           f"{med['flip_chance'] * 100:.0f} %)")
        swing_rows.append(f"| {family} | " + " | ".join(
            f"{med[f'K{h}']:.1f} / {med[f'B{h}']:.1f}" for h in SWINGS) + " |")
    print("\nThe joints' own motion, velocity reversals per second (steps above "
          f"{VELOCITY_STEP} rad/s per plant step), adaptive / stiff over the same times:\n")
    print("\n".join(motion_rows))
    print("\nK / B reversals per second counted with hysteresis (a turn after a swing of at "
          "least the given fraction of the gain's bound):\n")
    print("| family | " + " | ".join(f"swing >= {h * 100:.0f} %" for h in SWINGS) + " |")
    print("|---|" + "---|" * len(SWINGS))
    print("\n".join(swing_rows))


if __name__ == "__main__":
    main()
