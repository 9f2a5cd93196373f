"""`fall-diagram run|compare FILE`: simulate scenarios and compare gain strategies;
`fall-diagram sweep CAMPAIGN` and `report DIR`: campaigns of many falls."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fall_diagram.campaign.engines import EngineError, make_engine
from fall_diagram.campaign.report import write_report
from fall_diagram.campaign.spec import load_campaign, parse_set_values
from fall_diagram.campaign.sweep import run_campaign
from fall_diagram.plots import plot_all
from fall_diagram.scenario import METHODS, ScenarioError, load_scenario
from fall_diagram.simulate import OutputError, SimulationError, check_writable, run, stderr_progress

# Columns of comparison.md: (metrics key, header, format).
TABLE = (
    ("impact_time_s", "impact t (s)", "{:.4f}"),
    ("impact_speed_mps", "impact v (m/s)", "{:.2f}"),
    ("peak_imu_accel_z_mps2", "peak IMU a_z (m/s²)", "{:.0f}"),
    ("peak_imu_accel_z_filtered_mps2", "peak a_z 10 ms avg (m/s²)", "{:.0f}"),
    ("peak_imu_jerk_mps3", "peak jerk (m/s³)", "{:.0f}"),
    ("peak_imu_accel_z_filtered_after_10ms_mps2", "peak a_z avg, from impact+10 ms", "{:.0f}"),
    ("peak_imu_accel_filtered_norm_mps2", "peak |a| 10 ms avg (m/s²)", "{:.0f}"),
    ("peak_imu_accel_filtered_norm_after_10ms_mps2", "peak |a| avg, from impact+10 ms",
     "{:.0f}"),
    ("peak_imu_jerk_after_10ms_mps3", "peak jerk, from impact+10 ms", "{:.0f}"),
    ("knee_margin", "min R/L knee margin (rad)", "{:.3f}"),
    ("min_joint_limit_margin_rad", "min joint margin (rad)", "{:.3f}"),
    ("time_at_joint_limit_s", "time at a limit (s)", "{:.3f}"),
    ("max_torque_ratio", "max τ_cmd/τ_max", "{:.2f}"),
    ("torque_saturated_fraction", "saturated fraction", "{:.3f}"),
    ("peak_sole_force", "peak sole force (N)", "{:.0f}"),
    ("peak_gear_torque_ratio", "peak gear τ/τ_max", "{:.2f}"),
    ("peak_gear_torque_joint", "at joint", "{}"),
    ("peak_gear_torque_momentary_ratio", "peak gear τ / gear's momentary peak", "{:.2f}"),
    ("peak_gear_torque_momentary_joint", "at joint", "{}"),
    ("peak_joint_accel_radps2", "peak joint q̈ at impact (rad/s²)", "{:.0f}"),
    ("torso_impact_speed_mps", "torso impact v (m/s)", "{:.2f}"),
    ("head_impact_speed_mps", "head impact v (m/s)", "{:.2f}"),
    ("qp_failures", "QP failures", "{}"),
    ("detection_time_s", "fall detected (s)", "{:.3f}"),
    ("hand_to_bip", "hands to BIP, max (m)", "{:.3f}"),
    ("torso_orientation_error_at_impact_rad", "torso error at impact (rad)", "{:.3f}"),
    ("impact_spread_s", "impact spread (s)", "{:.3f}"),
    ("preimpact_qp_failures", "pre-impact QP failures", "{}"),
    ("realtime_factor", "real-time factor", "{:.2f}"),
)


def _cell(metrics: dict, key: str, fmt: str) -> str:
    if key == "knee_margin":
        margins = metrics.get("joint_limit_margin_rad", {})
        value = min(margins.get("R_KNEE_P", float("nan")), margins.get("L_KNEE_P", float("nan")))
    elif key == "hand_to_bip":
        d = metrics.get("first_hand_contact_to_bip_m") or {}
        value = max(d.values()) if d else None
    elif key == "peak_sole_force":
        f = metrics.get("peak_contact_force_N", {})
        value = max(f.get("r_sole", 0.0), f.get("l_sole", 0.0))
    else:
        value = metrics.get(key)
    if value is None:
        return "–"
    try:
        return fmt.format(value)
    except (TypeError, ValueError):
        return str(value)


def comparison_table(all_metrics: dict[str, dict]) -> str:
    # columns no method has a value for (e.g. the pre-impact ones of the drop) are left out
    cols = [c for c in TABLE if any(_cell(m, c[0], c[2]) != "–" for m in all_metrics.values())
            or c[0] in ("qp_failures",)]
    header = "| method | " + " | ".join(h for _, h, _ in cols) + " |"
    rule = "|---" * (len(cols) + 1) + "|"
    rows = [
        f"| {method} | " + " | ".join(_cell(m, k, f) for k, _, f in cols) + " |"
        for method, m in all_metrics.items()
    ]
    return "\n".join([header, rule, *rows]) + "\n"


def _f(value, spec: str = ".3f", unit: str = "") -> str:
    """A number for the summary, or "n/a" for a metric that does not apply (None)."""
    if value is None:
        return "n/a"
    return f"{value:{spec}}{unit}"


def _first_failure(t) -> str:
    """" (the first at 0.512 s)" after a QP's failure count, or nothing without one."""
    return "" if t is None else f" (the first at {t:.3f} s)"


def _summary(m: dict) -> str:
    imp = m.get("impact_time_s")
    if imp is None:
        first = "  no impact"
    else:
        first = (f"  first impact: {m.get('first_impact_body')} at {imp:.4f} s, "
                 f"{_f(m.get('impact_speed_mps'), '.2f')} m/s")
    lines = [
        f"scenario {m['scenario']}  method {m['method']}",
        first,
        f"  peak IMU a_z {_f(m['peak_imu_accel_z_mps2'], '.0f')} m/s^2 "
        f"(10 ms avg {_f(m['peak_imu_accel_z_filtered_mps2'], '.0f')}, after the first 10 ms "
        f"{_f(m.get('peak_imu_accel_z_filtered_after_10ms_mps2'), '.0f')}; magnitude, 10 ms avg "
        f"{_f(m.get('peak_imu_accel_filtered_norm_mps2'), '.0f')}, after the first 10 ms "
        f"{_f(m.get('peak_imu_accel_filtered_norm_after_10ms_mps2'), '.0f')}), "
        f"peak jerk {_f(m['peak_imu_jerk_mps3'], '.0f')} m/s^3",
        f"  min joint-limit margin {m['min_joint_limit_margin_rad']:.3f} rad "
        f"({m['min_joint_limit_margin_joint']}), time at a limit {m['time_at_joint_limit_s']:.3f} s, "
        f"{m['stop_arrivals']} stop arrivals"
        + (f" (fastest {m['max_stop_arrival_joint']} at "
           f"{m['max_stop_arrival_speed_radps']:.2f} rad/s)" if m["stop_arrivals"] else ""),
        f"  max tau_cmd/tau_max {m['max_torque_ratio']:.2f} ({m['max_torque_ratio_joint']}), "
        f"saturated fraction {m['torque_saturated_fraction']:.3f}",
    ]
    outcome = [f"final torso tilt {m['final_torso_tilt_rad']:.2f} rad"]
    if m.get("toppled") is not None:
        outcome.append("toppled" if m["toppled"] else "did not topple")
    outcome.append(f"at rest {_f(m['time_to_rest_s'], '.2f')} s after the first impact"
                   if m.get("at_rest_at_end") else "not at rest at the end")
    if m.get("head_contact"):
        outcome.append(f"HEAD CONTACT at {_f(m.get('head_impact_speed_mps'), '.2f')} m/s")
    if m.get("torso_contact"):
        outcome.append(f"torso/pelvis contact at {_f(m.get('torso_impact_speed_mps'), '.2f')} m/s")
    lines.append("  " + ", ".join(outcome))
    if m.get("fall_detected"):
        plan = m.get("landing_plan") or {}
        hands = plan.get("hands") or {}
        direction = m.get("fall_direction") or [float("nan")] * 2
        lines.append(
            f"  fall detected at {m['detection_time_s']:.3f} s, direction "
            f"({direction[0]:.2f}, {direction[1]:.2f}); "
            + ("no landing plan" if not plan else (
                ("front" if plan.get("front") else "back") + " fall, landing on "
                + ", ".join(sorted({v["surface"] for v in hands.values()}) or ["-"]))))
        d = m.get("first_hand_contact_to_bip_m") or {}
        if d:
            lines.append("  hands' first contact to BIP: " + ", ".join(
                f"{h} {v:.3f} m" for h, v in d.items()))
        if m.get("landing_search_failures"):
            lines.append(f"  landing search: {m['landing_search_failures']} failed searches "
                         "(the plan before them held)"
                         + _first_failure(m.get("landing_search_first_failure_s")))
        if m.get("torso_orientation_error_at_impact_rad") is not None:
            lines.append(f"  torso orientation error at impact "
                         f"{m['torso_orientation_error_at_impact_rad']:.3f} rad, impact spread "
                         f"{_f(m.get('impact_spread_s'))} s")
        if "preimpact_qp_ticks" in m:
            lines.append(f"  pre-impact QP: {m['preimpact_qp_ticks']} ticks, "
                         f"{m['preimpact_qp_failures']} failures"
                         + _first_failure(m.get("preimpact_qp_first_failure_s")) + ", "
                         f"{m['preimpact_qp_limits_relaxed']} with limits relaxed "
                         f"({m.get('preimpact_qp_ticks_to_landing')} and "
                         f"{m.get('preimpact_qp_limits_relaxed_to_landing')} up to the "
                         f"landing at {_f(m.get('landing_time_s'))} s)")
    elif m.get("fall_detected") is False:
        lines.append("  no fall detected")
    if "qp_failures" in m:
        if m.get("qp_ticks"):
            lines.append(
                f"  QP: {m['qp_ticks']} ticks ({m.get('qp_guard_ticks', 0)} by the torque guard), "
                f"{m['qp_failures']} failures" + _first_failure(m.get("qp_first_failure_s"))
                + f", solve median "
                f"{_f(m['qp_solve_ms_median'])} ms, tick median {_f(m['qp_tick_ms_median'])} ms")
        else:
            lines.append("  QP: no ticks (no impact)")
    lines.append(
        f"  {m['sim_time_s']:.2f} s simulated in {m['wall_time_s']:.1f} s "
        f"(real-time factor {_f(m['realtime_factor'], '.2f')})"
    )
    return "\n".join(lines)


def _out_dir(args, scenario) -> Path:
    return Path(args.out) if args.out else Path(scenario.output_dir) / scenario.name


def cmd_run(args) -> int:
    scenario = load_scenario(args.file, args.scenario)
    method = args.method or scenario.controller.method
    out = _out_dir(args, scenario)
    result = run(scenario, method, out, progress=stderr_progress(method),
                 record=False if args.no_recording else None)
    print(_summary(result.metrics))
    print(f"  wrote {out}/metrics.json, log.npz" + (", recording.html" if result.html else ""))
    return 0


def cmd_compare(args) -> int:
    scenario = load_scenario(args.file, args.scenario)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    for m in methods:
        if m not in METHODS:
            raise ScenarioError(f"--methods: '{m}' is not one of {', '.join(METHODS)}")
    out = _out_dir(args, scenario)
    check_writable(out)
    runs = {}
    for method in methods:
        runs[method] = run(scenario, method, out / method, progress=stderr_progress(method),
                           record=False if args.no_recording else None)
        print(_summary(runs[method].metrics))
    table = comparison_table({m: r.metrics for m, r in runs.items()})
    plots = plot_all(runs, out)
    env = scenario.environment
    (out / "comparison.md").write_text(
        f"# {scenario.name}: gain strategies compared\n\n"
        f"Scenario file `{args.file}`; plant step {scenario.plant.time_step} s, "
        f"{scenario.plant.contact_model} contact ({scenario.plant.discrete_contact_approximation}), "
        f"control period {scenario.controller.control_period} s; floor "
        f"{env.floor_stiffness:g} N/m, Hunt-Crossley {env.floor_dissipation:g} s/m, "
        f"friction {env.floor_friction:g}; robot pads "
        + (f"{scenario.model.pad_stiffness:g} N/m" if scenario.model.pad_stiffness is not None
           else "the model file's stiffness") + ", "
        + (f"{scenario.model.pad_dissipation:g} s/m" if scenario.model.pad_dissipation
           is not None else "the model file's dissipation")
        + " (docs/impact_physics.md).\n\n" + table
        + "\nGear torque: tau_m - I_r qdd, the torque through each drive's gear (rigid drive "
          "model), against the motor's limit.\n\n## Plots\n\n"
        + "".join(f"- [{p.stem.replace('_', ' ')}]({p.name})\n" for p in plots)
    )
    print()
    print(table)
    print(f"wrote {out}/comparison.md, " + ", ".join(p.name for p in plots)
          + f", and {out}/<method>/...")
    return 0


def cmd_sweep(args) -> int:
    methods = None
    if args.methods:
        methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    families = None
    if args.families:
        families = [f.strip() for f in args.families.split(",") if f.strip()]
    campaign = load_campaign(args.file, args.campaign, set_values=parse_set_values(args.set),
                             methods=methods, families=families)
    engine = make_engine(args.backend, args.workers, args.ray_address)
    out = Path(args.out) if args.out else Path("out") / "campaigns" / campaign.name
    check_writable(out)
    try:
        manifest = run_campaign(campaign, out, engine, resume=args.resume,
                                retry_failed=args.retry_failed, limit=args.limit,
                                keep_logs=args.keep_logs)
    except FileExistsError as e:
        raise OutputError(str(e)) from None
    report = write_report(out)
    session = manifest["sessions"][-1]
    print(f"campaign {campaign.name}: {session['runs_done']} runs done "
          f"({session['failed']} not ok), {session['skipped_finished']} already finished, "
          f"in {session['wall_time_s'] / 60:.1f} min")
    print(f"wrote {out}/results.parquet, {report}, and {out}/runs/<run>/")
    return 0


def cmd_report(args) -> int:
    report = write_report(Path(args.dir), Path(args.out) if args.out else None)
    print(f"wrote {report}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="fall-diagram",
        description="HRP-4 falls with adaptive PD gains (Samy et al., ICRA 2017) in Drake.",
    )
    sub = p.add_subparsers(dest="command", required=True)
    for name, help_ in (("run", "simulate one method"), ("compare", "simulate several methods")):
        s = sub.add_parser(name, help=help_)
        s.add_argument("file", help="scenario YAML file")
        s.add_argument("--scenario", help="scenario name in the file (needed if it has several)")
        s.add_argument("--out", help="output directory (default: <output_dir>/<scenario>)")
        s.add_argument("--no-recording", action="store_true", help="skip the Meshcat recording")
        if name == "run":
            s.add_argument("--method", choices=METHODS, help="override controller.method")
        else:
            s.add_argument("--methods", default=",".join(METHODS),
                           help=f"comma-separated methods (default: {','.join(METHODS)})")
    s = sub.add_parser("sweep", help="run a campaign of many falls (docs/campaigns.md)")
    s.add_argument("file", help="campaign YAML file")
    s.add_argument("--campaign", help="campaign name in the file (needed if it has several)")
    s.add_argument("--workers", type=int, help="runs in parallel (local default 1; ray "
                   "default: the local instance's 1, or the cluster's CPUs)")
    s.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local process pool (default) or Ray")
    s.add_argument("--ray-address", help="join this Ray cluster (default: start a local one)")
    s.add_argument("--out", help="output directory (default: out/campaigns/<campaign>)")
    s.add_argument("--resume", action="store_true",
                   help="skip the runs that already have a folder in --out")
    s.add_argument("--retry-failed", action="store_true",
                   help="with --resume: run again the runs that did not finish ok")
    s.add_argument("--limit", type=int, help="only the first N runs (in campaign order)")
    s.add_argument("--keep-logs", action="store_true", help="write each run's log.npz")
    s.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="set a parameter or scenario field in every family (repeatable; "
                   "VALUE is YAML), e.g. --set controller.adaptive.limit_damper_weight=0")
    s.add_argument("--methods", help="comma-separated methods of every family instead "
                   "of the campaign file's, e.g. --methods adaptive")
    s.add_argument("--families", help="comma-separated families of the campaign to run "
                   "(default: all), e.g. --families pushes,walls")
    s = sub.add_parser("report", help="rebuild a campaign's report from its results.parquet")
    s.add_argument("dir", help="the campaign's output directory")
    s.add_argument("--out", help="write the report to this .md file (its plots into "
                   "<name>_plots/ beside it) instead of DIR/report.md")
    return p


COMMANDS = {"run": cmd_run, "compare": cmd_compare, "sweep": cmd_sweep, "report": cmd_report}


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if getattr(args, "limit", None) is not None and args.limit < 1:
            raise ScenarioError("--limit: must be >= 1")
        if getattr(args, "workers", None) is not None and args.workers < 1:
            raise ScenarioError("--workers: must be >= 1")
        if getattr(args, "retry_failed", False) and not args.resume:
            raise ScenarioError("--retry-failed needs --resume")
        return COMMANDS[args.command](args)
    except (ScenarioError, OutputError, EngineError, FileNotFoundError) as e:
        message = str(e)
        if isinstance(e, ScenarioError) and args.command in ("run", "compare") \
                and not message.startswith(str(args.file)):
            # an error found while building the diagram (an unknown joint, a model that
            # Drake cannot load) names the scenario file too, as the loader's errors do
            message = f"{args.file}: {message}"
        print(f"fall-diagram: error: {message}", file=sys.stderr)
        return 2
    except SimulationError as e:  # one line, no traceback
        print(f"fall-diagram: error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
