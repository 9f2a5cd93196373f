"""Timing of fall_diagram.gain_qp.GainQp on a hand-built post-impact state (not a test).

    cd /work/main && PYTHONPATH=. python benchmarks/bench_gain_qp.py [--ticks 200]
        [--blas-threads 1|default] [--quick]

Model: the project's HRP-4 (models/hrp4/hrp4.urdf, nv = 36, 30 actuators) when present,
else a mesh-less copy of the reference description (shared/reference/hrp4.urdf), else the
small biped of tests/test_gain_qp.py. Both soles flat on the ground (8 corner points), the
torso falling at 1.5 m/s onto the feet, S = both legs (12 joints). Every tick uses a
different state (the joint velocities decay over the run) so that updates, warm starts and
solves see a changing problem. Each variant runs its ticks in blocks, and the blocks of
all variants alternate over 4 rounds so that they share the machine's conditions.
Prints markdown tables (median and p99, ms).
"""

import os
import sys

# BLAS threads must be chosen before numpy is imported. Small matrix products (36 x 92)
# are slower with OpenBLAS' thread pool than on one thread; a control process should set
# OPENBLAS_NUM_THREADS=1. "--blas-threads default" keeps the library default.
_bt = "1"
if "--blas-threads" in sys.argv:
    _bt = sys.argv[sys.argv.index("--blas-threads") + 1]
if _bt != "default":
    os.environ["OPENBLAS_NUM_THREADS"] = _bt

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import importlib.util  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
import xml.etree.ElementTree as ET  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pydrake  # noqa: E402
from pydrake.multibody.parsing import Parser  # noqa: E402
from pydrake.multibody.plant import MultibodyPlant  # noqa: E402

from fall_diagram.gain_qp import GainQp, GainQpConfig, available_solvers  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def _load_test_module():
    spec = importlib.util.spec_from_file_location("_t_gain_qp",
                                                  REPO / "tests" / "test_gain_qp.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


T = _load_test_module()

# JVRC-1 reflected drive inertias (DESIGN.md section 7) for the reference fallback.
_ROTOR = {"HIP_P": 0.193, "HIP_R": 0.181, "HIP_Y": 0.124, "KNEE": 0.131, "ANKLE_P": 0.134,
          "ANKLE_R": 0.065, "CHEST": 0.15, "NECK": 0.058, "SHOULDER": 0.12, "ELBOW": 0.11,
          "WRIST": 0.1}


def _reference_hrp4_urdf(path: Path) -> str:
    """Mesh-less reference HRP-4: root `body`, fingers welded, 30 actuated joints."""
    root = ET.parse(path).getroot()
    for link in list(root.findall("link")):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
        if link.get("name") == "base_link":
            root.remove(link)
    for j in list(root.findall("joint")):
        name = j.get("name")
        if name == "waist":
            root.remove(j)
            continue
        for el in j.findall("mimic"):
            j.remove(el)
        if j.get("type") != "revolute":
            continue
        if "HAND" in name or "_F" in name:
            j.set("type", "fixed")
            for t in ("limit", "axis", "dynamics", "safety_controller"):
                for el in j.findall(t):
                    j.remove(el)
            continue
        rot = next((v for k, v in _ROTOR.items() if k in name), 0.1)
        tr = ET.SubElement(root, "transmission", {"type": "SimpleTransmission",
                                                  "name": name + "_tr"})
        act = ET.SubElement(tr, "actuator", {"name": name})
        ET.SubElement(act, "{http://drake.mit.edu}rotor_inertia", {"value": str(rot)})
        ET.SubElement(tr, "joint", {"name": name})
        ET.SubElement(tr, "mechanicalReduction").text = "1"
    ET.register_namespace("drake", "http://drake.mit.edu")
    return ET.tostring(root, encoding="unicode")


def load_model():
    """(plant, case, description)."""
    if T.HRP4_URDF.exists() and T.HRP4_PACKAGE.exists():
        plant = MultibodyPlant(0.0)
        parser = Parser(plant)
        parser.package_map().AddPackageXml(str(T.HRP4_PACKAGE))
        parser.AddModels(url=T.HRP4_URL)
        plant.Finalize()
        return plant, T.hrp4_case(plant), "HRP-4 (models/hrp4/hrp4.urdf)"
    for ref in (REPO.parent / "shared" / "reference" / "hrp4.urdf",
                Path("/work/shared/reference/hrp4.urdf")):
        if ref.exists():
            plant = MultibodyPlant(0.0)
            Parser(plant).AddModelsFromString(_reference_hrp4_urdf(ref), "urdf")
            plant.Finalize()
            return plant, T.hrp4_case(plant), f"HRP-4 (mesh-less copy of {ref})"
    plant = T.make_test_plant()
    return plant, T.biped_case(plant), "small test biped (tests/test_gain_qp.py)"


def state_sequence(case, n):
    """n velocity vectors: the post-impact velocity decaying to 30 % over the run."""
    v0 = case.plant.GetVelocities(case.ctx).copy()
    rng = np.random.default_rng(1)
    return [v0 * (1.0 - 0.7 * k / max(1, n - 1)) + 1e-3 * rng.normal(size=v0.shape)
            for k in range(n)]


@dataclasses.dataclass
class Variant:
    name: str
    config: GainQpConfig


def variants(quick: bool):
    av = set(available_solvers())
    out = []

    def add(name, **kw):
        solver = kw.get("solver", "clarabel")
        if solver in av:
            out.append(Variant(name, GainQpConfig(**kw)))

    add("clarabel full (default)")
    add("clarabel reduced", formulation="reduced")
    add("clarabel full, tol 1e-6, no iter. refinement",
        solver_options={"tol_gap_abs": 1e-6, "tol_gap_rel": 1e-6, "tol_feas": 1e-6,
                        "iterative_refinement_enable": 0})
    add("clarabel full, no qdd box", qdd_bound=None)
    add("clarabel full, Ng = 3", num_generators=3)
    add("osqp full", solver="osqp")
    add("osqp reduced", solver="osqp", formulation="reduced")
    if not quick:
        add("osqp full, no warm start", solver="osqp", warm_start=False)
        add("osqp full, K,B unscaled (k=K, b=B)", solver="osqp", k_scale=1.0, b_scale=1.0)
        add("osqp full, k=K/1000, b=B/100", solver="osqp", k_scale=1000.0, b_scale=100.0)
        add("osqp full, eps 1e-4, no polish", solver="osqp",
            solver_options={"eps_abs": 1e-4, "eps_rel": 1e-4, "polishing": 0})
    add("daqp full", solver="daqp")
    add("daqp reduced", solver="daqp", formulation="reduced")
    add("daqp full, 3d point rows", solver="daqp", contact_velocity_mode="3d")
    add("daqp full, normal rows", solver="daqp", contact_velocity_mode="normal")
    add("daqp reduced, normal rows", solver="daqp", formulation="reduced",
        contact_velocity_mode="normal")
    add("daqp full, Ng = 3", solver="daqp", num_generators=3)
    add("daqp full, no qdd box", solver="daqp", qdd_bound=None)
    add("daqp reduced, no qdd box", solver="daqp", formulation="reduced", qdd_bound=None)
    add("daqp reduced, no qdd box, Ng = 3", solver="daqp", formulation="reduced",
        qdd_bound=None, num_generators=3)
    add("daqp full, no qdd box, Ng = 3", solver="daqp", qdd_bound=None, num_generators=3)
    if not quick:
        add("scs full", solver="scs")
    for s in ("gurobi", "mosek"):
        add(f"{s} full", solver=s)
    return out


def _drake_version():
    try:
        from importlib.metadata import version
        return version("drake")
    except Exception:  # noqa: BLE001
        return getattr(pydrake, "__version__", "?")


def pct(a, p):
    return float(np.percentile(np.asarray(a) * 1e3, p))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ticks", type=int, default=200)
    ap.add_argument("--blas-threads", default="1")
    ap.add_argument("--quick", action="store_true", help="fewer variants")
    ap.add_argument("--only", default="", help="keep the variants whose name contains this")
    args = ap.parse_args()
    plant, case, desc = load_model()
    ctx = case.ctx
    vs = [v for v in variants(args.quick) if args.only in v.name]
    qps = [GainQp(plant, v.config, control_period=0.005, selected_joints=case.selected)
           for v in vs]
    seq = state_sequence(case, args.ticks)
    warm = 10
    rounds = 4
    rec = {v.name: [] for v in vs}
    # Each variant runs its ticks in consecutive blocks (as a controller using one solver
    # would, caches hot), and the blocks of all variants alternate over `rounds` rounds so
    # that slow phases of the machine are shared.
    chunks = np.array_split(np.arange(args.ticks), rounds)
    for r, chunk in enumerate(chunks):
        for v, qp in zip(vs, qps):
            ks = ([0] * warm if r == 0 else []) + list(chunk)
            for i, k in enumerate(ks):
                plant.SetVelocities(ctx, seq[k])
                sol = qp.solve(ctx, case.points, case.q_ref, case.v_ref, case.q_posture)
                if r > 0 or i >= warm:
                    rec[v.name].append(sol)
    print(f"# gain QP benchmark: {desc}")
    print(f"nv = {plant.num_velocities()}, actuators = {plant.num_actuators()}, "
          f"contact points = {len(case.points)}, |S| = {len(case.selected)}, "
          f"ticks = {args.ticks} (+{warm} warm-up), OPENBLAS_NUM_THREADS = "
          f"{os.environ.get('OPENBLAS_NUM_THREADS', 'default')}")
    print(f"drake {_drake_version()}, python {platform.python_version()}, "
          f"{platform.machine()}, {os.cpu_count()} cpus; solvers here: "
          f"{', '.join(available_solvers())}")
    print()
    base = None
    print("| variant | ok | iters | dynamics | update (in place) | solve med / p99 | "
          "tick med | tick p99 | tick / default | failures |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for v in vs:
        sols = rec[v.name]
        ok = sum(s.success for s in sols)
        dyn = [s.dynamics_time for s in sols]
        upd = [s.update_time - s.dynamics_time for s in sols]
        slv = [s.solve_time for s in sols]
        tot = [s.total_time for s in sols]
        its = [s.iterations for s in sols if s.iterations is not None]
        med = pct(tot, 50)
        if base is None:
            base = med
        it = f"{np.median(its):.0f}" if its else "-"
        counts = {}
        for s in sols:
            if not s.success:
                counts[s.status] = counts.get(s.status, 0) + 1
        fails = ", ".join(f"{n} x {st}" for st, n in counts.items()) or "-"
        print(f"| {v.name} | {ok}/{len(sols)} | {it} | {pct(dyn, 50):.3f} | "
              f"{pct(upd, 50):.3f} | {pct(slv, 50):.3f} / {pct(slv, 99):.3f} | {med:.3f} | "
              f"{pct(tot, 99):.3f} | {med / base:.2f} | {fails} |")
    # Agreement of the answers with the default variant (last tick).
    ref = rec[vs[0].name][-1]
    print()
    print("Agreement with the default at the last tick: max |tau_S - tau_S(default)| (Nm), "
          "relative cost difference.")
    print()
    print("| variant | max dtau_S | d cost / cost |")
    print("|---|---|---|")
    for v in vs[1:]:
        s = rec[v.name][-1]
        if s.success and ref.success:
            print(f"| {v.name} | {np.abs(s.tau_S - ref.tau_S).max():.3g} | "
                  f"{abs(s.cost - ref.cost) / (1 + abs(ref.cost)):.1e} |")
        else:
            print(f"| {v.name} | failed: {s.status} | |")
    # Build a new program vs update in place.
    print()
    print("Building a new MathematicalProgram (new contact configuration) vs updating the "
          "cached one in place (median of 50, ms):")
    print()
    print("| formulation | build program | build + first tick | cached tick (update + "
          "solve) |")
    print("|---|---|---|---|")
    for form in ("full", "reduced"):
        cfg = GainQpConfig(formulation=form)
        qp = GainQp(plant, cfg, control_period=0.005, selected_joints=case.selected)
        b, f, c = [], [], []
        for _ in range(50):
            qp.clear_cache()
            t0 = time.perf_counter()
            qp._get_program(case.points, np.array([p.p_BC for p in case.points], float))
            b.append(time.perf_counter() - t0)
            qp.clear_cache()
            s1 = qp.solve(ctx, case.points, case.q_ref, case.v_ref, case.q_posture)
            s2 = qp.solve(ctx, case.points, case.q_ref, case.v_ref, case.q_posture)
            assert s1.program_built and not s2.program_built
            f.append(s1.total_time)
            c.append(s2.total_time)
        print(f"| {form} | {pct(b, 50):.3f} | {pct(f, 50):.3f} | {pct(c, 50):.3f} |")


if __name__ == "__main__":
    main()
