"""The campaign report: tables and plots from results.parquet alone (never a simulation).

`fall-diagram report DIR` rebuilds DIR/report.md and DIR/*.png from DIR/results.parquet
(and DIR/manifest.json for the campaign's description and wall time).
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import yaml  # noqa: E402

from fall_diagram.campaign import store  # noqa: E402
from fall_diagram.campaign.runner import OK  # noqa: E402
from fall_diagram.landing import HANDS  # noqa: E402
from fall_diagram.scenario import METHODS  # noqa: E402

# (column, label) of the damage metrics summarised by median / p90 / max.
DAMAGE = (
    ("peak_imu_accel_z_filtered_mps2", "10 ms IMU peak, z (m/s²)"),
    ("peak_imu_accel_z_filtered_after_10ms_mps2", "IMU z peak after the first 10 ms (m/s²)"),
    ("peak_imu_accel_filtered_norm_mps2", "10 ms IMU peak, magnitude (m/s²)"),
    ("peak_imu_accel_filtered_norm_after_10ms_mps2",
     "IMU magnitude peak after the first 10 ms (m/s²)"),
    ("peak_contact_force_max_N", "peak contact force (N)"),
    ("max_torque_ratio", "max τ_cmd/τ_max"),
    ("peak_gear_torque_ratio", "peak gear τ/τ_max"),
    ("peak_gear_torque_momentary_ratio", "peak gear τ / momentary peak"),
    ("peak_joint_accel_radps2", "peak joint q̈ at impact (rad/s²)"),
)
# The 45-degree sectors of a push direction, from the robot's front counter-clockwise.
SECTORS = ("front", "front-left", "left", "back-left", "back", "back-right", "right",
           "front-right")
COLORS = {"stiff": "tab:red", "oneshot": "tab:orange", "zero": "tab:gray",
          "adaptive": "tab:blue"}


def push_sector(azimuth_deg: float) -> str:
    """The 45° sector of a push direction (0 = the robot's front, 90 = its left)."""
    return SECTORS[int(((azimuth_deg + 22.5) % 360.0) // 45.0)]


def _methods(df: pd.DataFrame) -> list[str]:
    present = list(dict.fromkeys(df["method"]))
    return [m for m in METHODS if m in present] + [m for m in present if m not in METHODS]


def _num(x: float, digits: int = 0) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    return f"{x:.{digits}f}"


def _rate(series: pd.Series) -> str:
    """'k/n (p %)' of a boolean column, over the rows where it applies (not null)."""
    s = series.dropna()
    if len(s) == 0:
        return "–"
    k = int(s.astype(bool).sum())
    return f"{k}/{len(s)} ({100.0 * k / len(s):.0f} %)"


def _stats(series: pd.Series, digits: int) -> str:
    s = pd.to_numeric(series, errors="coerce").dropna()
    if len(s) == 0:
        return "–"
    return (f"{_num(s.median(), digits)} / {_num(s.quantile(0.9), digits)} / "
            f"{_num(s.max(), digits)}")


def _col(df: pd.DataFrame, name: str) -> pd.Series:
    return df[name] if name in df else pd.Series([None] * len(df), index=df.index, dtype=object)


def summary_table(df: pd.DataFrame, group: str = "method") -> str:
    """One row per value of `group` (a method): counts, damage metrics as
    median / p90 / max, outcome rates, QP failures, real-time factor."""
    header = ["method", "runs", "not ok"] + [label + " med/p90/max" for _, label in DAMAGE] + [
        "toppled", "landed standing", "stop arrival", "leg/torso stop arrival", "head contact",
        "torso contact", "runs with QP failures", "real-time factor (median)"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for key, rows in df.groupby(group, sort=False):
        ok = rows[rows["status"] == OK]
        qp_fail = (pd.to_numeric(_col(ok, "qp_failures"), errors="coerce").fillna(0)
                   + pd.to_numeric(_col(ok, "preimpact_qp_failures"), errors="coerce").fillna(0))
        cells = [str(key), str(len(rows)), str(int((rows["status"] != OK).sum()))]
        cells += [_stats(_col(ok, col), 2 if col == "max_torque_ratio" else 0)
                  for col, _ in DAMAGE]
        cells += [_rate(_col(ok, "toppled")), _rate(_col(ok, "landed_standing")),
                  _rate(pd.to_numeric(_col(ok, "stop_arrivals"), errors="coerce") > 0),
                  _rate(pd.to_numeric(_col(ok, "stop_arrivals_legs_torso"),
                                      errors="coerce") > 0),
                  _rate(_col(ok, "head_contact")), _rate(_col(ok, "torso_contact")),
                  _rate(qp_fail > 0) if len(ok) else "–",
                  _num(pd.to_numeric(_col(ok, "realtime_factor"), errors="coerce").median(), 2)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def gains_table(df: pd.DataFrame) -> str:
    """The adaptive gains per family (docs/campaigns.md): runs whose selected joints'
    commanded torque stays within 1.05 x their limits at every plant step, its largest
    ratio, the median over runs of the K and B direction reversals per second, of the
    fraction of joint-ticks at a gain bound and of the loaded joint-ticks with K = B = 0,
    the runs above 2 % of the latter, and the torque guard's extra ticks. Empty when no
    run has gain metrics."""
    ok = df[(df["status"] == OK) & df["max_selected_torque_ratio"].notna()] \
        if "max_selected_torque_ratio" in df else df.iloc[0:0]
    if ok.empty:
        return ""
    header = ["family", "method", "runs with gains", "selected τ <= 1.05 x τ_max",
              "largest ratio", "K reversals / s (median)", "B reversals / s (median)",
              "at a bound (median)", "K = B = 0 loaded (median)", "runs with K = B = 0 > 2 %",
              "guard ticks med / max"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for (family, method), rows in ok.groupby(["family", "method"], sort=False):
        ratio = pd.to_numeric(rows["max_selected_torque_ratio"], errors="coerce")
        zero = pd.to_numeric(_col(rows, "gain_zero_fraction"), errors="coerce")
        guard = pd.to_numeric(_col(rows, "qp_guard_ticks"), errors="coerce")
        cells = [str(family), str(method), str(len(rows)), _rate(ratio <= 1.05),
                 _num(ratio.max(), 3),
                 _num(pd.to_numeric(_col(rows, "gain_K_reversals_per_s_median"),
                                    errors="coerce").median(), 1),
                 _num(pd.to_numeric(_col(rows, "gain_B_reversals_per_s_median"),
                                    errors="coerce").median(), 1),
                 _num(pd.to_numeric(_col(rows, "gain_at_bound_fraction"),
                                    errors="coerce").median(), 2),
                 _num(zero.median(), 3), str(int((zero > 0.02).sum())),
                 f"{_num(guard.median(), 1)} / {_num(guard.max(), 0)}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _num_col(df: pd.DataFrame, name: str) -> pd.Series:
    return pd.to_numeric(_col(df, name), errors="coerce")


def preimpact_table(df: pd.DataFrame) -> str:
    """The pre-impact stage per family and method, over the finished runs in which its QP
    ran: who touched first (a hand; the torso or pelvis), head contact, the median over
    the hands that touched of each one's distance to its BIP at its first contact (in its
    surface's plane), the median torso orientation error
    at the first hand contact over the falls whose target the yaw joints can reach, QP
    failures, and the ticks solved with the limits relaxed, over the whole run and up to
    the landing (docs/campaigns.md). Where the time-reachable rule moved a BIP
    (`controller.reshaping.bip_reach_speed`), a column after the BIP distance gives the
    same median against the paper's BIP. Empty when no run has a pre-impact stage."""
    ok = df[(df["status"] == OK) & (_num_col(df, "preimpact_qp_ticks") > 0)] \
        if "preimpact_qp_ticks" in df else df.iloc[0:0]
    if ok.empty:
        return ""
    header = ["family", "method", "falls", "hands first", "torso or pelvis first",
              "head contact", "hand to BIP at its contact (m, median over hands)",
              "torso error, reachable (rad, median; falls)", "runs with QP failures",
              "relaxed ticks (whole run)", "relaxed ticks (to the landing)"]
    hands = [c for c in (f"first_hand_contact_to_bip_m.{h}" for h in HANDS) if c in ok]
    paper = [f"first_hand_contact_to_paper_bip_m.{h}" for h in HANDS]
    # with the time-reachable rule (controller.reshaping.bip_reach_speed) the BIP the
    # tasks drove to is not the paper's: then the distance to the paper's BIP too
    moved = bool(hands) and all(c in ok for c in paper) and bool(
        (ok[paper].apply(pd.to_numeric, errors="coerce").to_numpy(dtype=float)
         - ok[hands].apply(pd.to_numeric, errors="coerce").to_numpy(dtype=float)
         > 1e-9).any())
    if moved:
        header.insert(7, "hand to the paper's BIP (m, median over hands)")
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]

    def over_hands(rows, columns) -> pd.Series:
        return (pd.Series(rows[columns].apply(pd.to_numeric, errors="coerce")
                          .to_numpy(dtype=float).ravel()).dropna()
                if columns else pd.Series(dtype=float))
    for (family, method), rows in ok.groupby(["family", "method"], sort=False):
        first = _col(rows, "first_contact_body").astype(str)
        # every hand that touched, each at its first contact (the issue's "hand-to-BIP
        # distance at hand contact"; the nearer hand's alone flattered the falls where
        # one hand lands far off)
        bip = over_hands(rows, hands)
        reach = _num_col(rows, "torso_target_beyond_reach_rad") <= 1e-6
        err = _num_col(rows, "torso_orientation_error_at_impact_rad")[reach].dropna()

        def share(num, den):
            n, d = _num_col(rows, num).sum(), _num_col(rows, den).sum()
            return f"{int(n)}/{int(d)} ({100.0 * n / d:.1f} %)" if d > 0 else "–"

        cells = [str(family), str(method), str(len(rows)),
                 _rate(first.str.endswith("hand")),
                 _rate(first.isin(["torso", "pelvis"])),
                 _rate(_col(rows, "head_contact").fillna(False).astype(bool)),
                 _num(bip.median(), 2) if bip.notna().any() else "–",
                 f"{_num(err.median(), 2)} ({len(err)})" if len(err) else "–",
                 _rate(_num_col(rows, "preimpact_qp_failures").fillna(0) > 0),
                 share("preimpact_qp_limits_relaxed", "preimpact_qp_ticks"),
                 share("preimpact_qp_limits_relaxed_to_landing",
                       "preimpact_qp_ticks_to_landing")]
        if moved:
            far = over_hands(rows, paper)
            cells.insert(7, _num(far.median(), 2) if len(far) else "–")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _ordered(df: pd.DataFrame) -> pd.DataFrame:
    order = {m: i for i, m in enumerate(_methods(df))}
    return df.sort_values("method", key=lambda s: s.map(order), kind="stable")


def failures_table(df: pd.DataFrame) -> str:
    bad = df[df["status"] != OK]
    if bad.empty:
        return "No run failed.\n"
    lines = ["| run | status | error |", "|---|---|---|"]
    for _, r in bad.iterrows():
        error = str(r["error"] or "").replace("|", "/").replace("\n", " ")[:200]
        lines.append(f"| {r['run_id']} | {r['status']} | {error} |")
    return "\n".join(lines) + "\n"


def _boxplots(df: pd.DataFrame, path: Path) -> Path:
    ok = df[df["status"] == OK]
    families = list(dict.fromkeys(ok["family"]))
    methods = _methods(ok)
    ncol = (len(DAMAGE) + 1) // 2
    fig, axes = plt.subplots(2, ncol, figsize=(4.2 * ncol, 8.4), squeeze=False)
    for ax in axes.ravel()[len(DAMAGE):]:
        ax.set_visible(False)
    for ax, (col, label) in zip(axes.ravel(), DAMAGE):
        width = 0.8 / max(1, len(methods))
        for j, method in enumerate(methods):
            data = [pd.to_numeric(_col(ok[(ok["family"] == f) & (ok["method"] == method)], col),
                                  errors="coerce").dropna().to_numpy() for f in families]
            pos = np.arange(len(families)) + (j - (len(methods) - 1) / 2) * width
            keep = [k for k, d in enumerate(data) if len(d)]
            if not keep:
                continue
            b = ax.boxplot([data[k] for k in keep], positions=pos[keep], widths=width * 0.9,
                           patch_artist=True, showfliers=True,
                           flierprops={"markersize": 2})
            for patch in b["boxes"]:
                patch.set_facecolor(COLORS.get(method, "tab:green"))
                patch.set_alpha(0.6)
        ax.set_xticks(np.arange(len(families)), families)
        ax.set_title(label, fontsize=10)
        if col == "max_torque_ratio":
            ax.set_yscale("log")
        ax.grid(axis="y", alpha=0.3)
    handles = [plt.Rectangle((0, 0), 1, 1, color=COLORS.get(m, "tab:green"), alpha=0.6)
               for m in methods]
    if methods:
        fig.legend(handles, methods, loc="upper center", ncol=len(methods))
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _polar(df: pd.DataFrame, family: str, path: Path) -> Path:
    """Per push azimuth (the grid's, or 45-degree sectors when they are drawn at random):
    the median 10 ms IMU peak (magnitude), and the fractions of runs with a leg or torso stop
    arrival, with a hand as the first body to touch anything, and with a head contact."""
    rows = df[(df["family"] == family) & (df["status"] == OK)]
    fig, axes = plt.subplots(2, 2, subplot_kw={"projection": "polar"}, figsize=(10, 9.6))
    hands = set(HANDS)
    panels = (
        (lambda r: pd.to_numeric(_col(r, "peak_imu_accel_filtered_norm_mps2"),
                                 errors="coerce"),
         "10 ms IMU peak, magnitude (m/s²), median", "median"),
        (lambda r: pd.to_numeric(_col(r, "stop_arrivals_legs_torso"), errors="coerce") > 0,
         "runs with a leg or torso stop arrival (fraction)", "rate"),
        (lambda r: _col(r, "first_contact_body").isin(hands),
         "runs whose first contact is a hand (fraction)", "rate"),
        (lambda r: _col(r, "head_contact").fillna(False).astype(bool),
         "runs with a head contact (fraction)", "rate"))
    az_all = pd.to_numeric(rows["p_push_azimuth_deg"], errors="coerce")
    sectors = az_all.nunique() > 16  # drawn at random: 45-degree sectors
    for ax, (value, title, how) in zip(axes.ravel(), panels):
        for method in _methods(rows):
            r = rows[rows["method"] == method]
            values = value(r).astype(float)
            az = pd.to_numeric(r["p_push_azimuth_deg"], errors="coerce")
            if sectors:
                az = (np.round(az / 45.0) * 45.0) % 360.0
            g = values.groupby(az).mean() if how == "rate" else values.groupby(az).median()
            g = g.sort_index()
            if g.empty:
                continue
            theta = np.radians(np.r_[g.index.to_numpy(dtype=float), g.index[0]])
            ax.plot(theta, np.r_[g.to_numpy(dtype=float), g.iloc[0]], "o-", ms=3,
                    color=COLORS.get(method), label=method)
        if how == "rate":
            ax.set_ylim(0.0, 1.05)
        ax.set_theta_zero_location("N")  # the robot's front up, its left to the left
        ax.set_title(title, fontsize=10)
    axes[0, 0].legend(loc="lower left", bbox_to_anchor=(-0.25, -0.15), fontsize=8)
    fig.suptitle(f"{family}: against the push direction (0° = front, 90° = the robot's left"
                 + ("; 45° sectors" if sectors else "") + ")", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _drop_height(df: pd.DataFrame, family: str, path: Path) -> Path:
    rows = df[(df["family"] == family) & (df["status"] == OK)]
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for method in _methods(rows):
        r = rows[rows["method"] == method]
        ax.scatter(pd.to_numeric(r["p_drop_height"]),
                   pd.to_numeric(_col(r, "peak_imu_accel_z_filtered_mps2")), s=10,
                   color=COLORS.get(method), label=method, alpha=0.7)
    ax.set_xlabel("drop height (m)")
    ax.set_ylabel("10 ms IMU peak (m/s²)")
    ax.set_title(f"{family}: drop height against the 10 ms IMU peak", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _yaml_value(value) -> str:
    """A --set value as YAML that reads back as the same value (2e-06 would be a string)."""
    text = yaml.safe_dump(value, default_flow_style=True).strip()
    return text.removesuffix("...").strip()


def _sweep_options(manifest: dict) -> str:
    """The `fall-diagram sweep` options a campaign folder's manifest records beyond the
    file and the workers: the campaign's name, --methods, --families, --set, --keep-logs."""
    overrides = manifest.get("overrides") or {}
    text = f" --campaign {manifest['campaign']}" if manifest.get("campaign") else ""
    if overrides.get("methods"):
        text += " --methods " + ",".join(overrides["methods"])
    if overrides.get("families"):
        text += " --families " + ",".join(overrides["families"])
    for key, value in (overrides.get("set") or {}).items():
        text += f" --set {key}={_yaml_value(value)}"
    if any(s.get("keep_logs") for s in manifest.get("sessions", [])):
        text += " --keep-logs"
    return text


def write_report(out: Path, markdown: Path | None = None) -> Path:
    """Writes the report of the campaign folder `out` from out/results.parquet: to
    out/report.md with its plots beside it, or to `markdown` with its plots in a folder
    "<markdown stem>_plots" beside it (docs/fall_suite.md). Returns the report's path."""
    out = Path(out)
    report = Path(markdown) if markdown is not None else out / "report.md"
    plot_dir = report.parent / f"{report.stem}_plots" if markdown is not None else out
    plot_dir.mkdir(parents=True, exist_ok=True)
    results = out / store.RESULTS
    if not results.is_file():
        raise FileNotFoundError(f"{results}: no results (run fall-diagram sweep first)")
    df = _ordered(pd.read_parquet(results))
    manifest = store.read_manifest(out)
    name = manifest.get("campaign", out.name)
    v = manifest.get("versions", {})
    wall = manifest.get("wall_time_s")
    text = [f"# Campaign `{name}`\n",
            f"{len(df)} runs ({df['fall_id'].nunique()} falls x {len(_methods(df))} methods), "
            f"{int((df['status'] == OK).sum())} ok. Campaign file "
            f"`{manifest.get('campaign_file', '?')}`; engine {manifest.get('engine', '?')} with "
            f"{manifest.get('workers', '?')} workers; wall time of its sessions "
            + (f"{wall / 60:.1f} min" if wall else "?")
            + f"; drake {v.get('drake', '?')}, Python {v.get('python', '?')}, code "
            f"{v.get('code') or '?'}"
            + (f" (source hash {v['source']})" if v.get("source") else "") + ". Made by "
            f"`fall-diagram sweep {manifest.get('campaign_file', '?')} --workers "
            f"{manifest.get('workers', '?')}"
            + _sweep_options(manifest) + f" --out {out}`; rebuild with `fall-diagram report {out}"
            + (f" --out {report}" if markdown is not None else "") + "`.\n",
            "Cells give median / 90th percentile / max over the runs that finished. "
            "\"toppled\" counts feet-first landings only (torso tilt above 1 rad at the end); "
            "\"landed standing\": a feet-first landing not toppled, at rest, with no leg or "
            "torso joint at its stop and no head, torso or pelvis contact; "
            "\"stop arrival\": runs in which a joint reached a position limit faster than "
            "0.2 rad/s; contact rates: runs in which the head, or the torso or pelvis, "
            "touched anything (docs/campaigns.md).\n",
            ]
    # a session may carry a note (e.g. runs reused from another folder): shown as given
    notes = [str(x["note"]) for x in manifest.get("sessions", []) if isinstance(x, dict)
             and x.get("note")]
    if notes:
        text.append("Note: " + " ".join(notes) + "\n")
    text += ["## All runs\n", summary_table(df)]
    gains = gains_table(df)
    if gains:
        text += ["## Adaptive gains\n",
                 "The gain QP's selected joints after their impact, before rest (docs/"
                 "campaigns.md): the torque promise at every plant step, gain reversals, "
                 "gains at a bound, servo-off joint-ticks, torque-guard ticks.\n", gains]
    pre = preimpact_table(df)
    if pre:
        text += ["## The pre-impact stage\n",
                 "Falls with a pre-impact stage (docs/tasks.md): the first contact, head "
                 "contact, the first hand's contact against its BIP (in its surface's "
                 "plane), the torso's error at the first hand contact where the yaw joints "
                 "can reach its target, and the pre-impact QP's relaxed ticks over the run "
                 "and up to the landing (the first contact of a body other than a sole).\n",
                 pre]
    plots = [_boxplots(df, plot_dir / "damage_boxplots.png")]
    for family, rows in df.groupby("family", sort=False):
        text += [f"## Family `{family}`\n", summary_table(rows)]
        if "p_push_azimuth_deg" in rows and rows["p_push_azimuth_deg"].notna().any():
            sectors = rows["p_push_azimuth_deg"].astype(float).map(push_sector)
            text.append("By push direction (45° sectors; front = 0°, left = 90°):\n")
            for sector in SECTORS:
                part = rows[sectors == sector]
                if len(part):
                    text += [f"### {family}, {sector}\n", summary_table(part)]
            if rows["p_push_azimuth_deg"].nunique() >= 4:
                plots.append(_polar(df, family, plot_dir / f"{family}_azimuth.png"))
        if "p_drop_height" in rows and rows["p_drop_height"].notna().any():
            if rows["p_drop_height"].nunique() >= 3:
                plots.append(_drop_height(df, family, plot_dir / f"{family}_drop_height.png"))
    text += ["## Plots\n"] + [f"![{p.stem}]({p.relative_to(report.parent)})\n" for p in plots]
    text += ["## Runs that did not finish\n", failures_table(df)]
    report.write_text("\n".join(text))
    return report
