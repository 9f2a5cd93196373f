"""The arms' reachable-workspace polyhedra (paper IV-B), computed offline from the model.

"The arms' workspace gives two polyhedra which are split in two by the coronal plane, leading
to one polyhedron for reachable front fall points and one for reachable back fall points. We
also compute the centroid of each polyhedron. Note that these are calculated off-line only
once and are associated with the geometric model of the robot."

For each arm: sample the seven arm joints within their position limits, take the hand
point (frame ``r_hand``/``l_hand``) relative to the shoulder frame (``r_shoulder``/
``l_shoulder``, at the shoulder joints' common origin) expressed in the torso frame, add
the workspace's extreme points in 400 directions (gradient ascent from the best samples,
``support_points``), build the convex hull of all those points and clip it by the coronal
plane through the shoulder (torso x = 0): front = hull with x >= 0, back = hull with
x <= 0. Each part is stored with its
vertices, its H-representation A x <= b (unit rows) and its volume centroid.

Regenerate the data file (models/hrp4/arm_workspace.json) with

    python -m fall_diagram.arm_workspace

The hulls use Drake's Qhull wrappers (VPolytope / HPolyhedron); loading the file needs numpy
only (``load_arm_workspace``).
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import math
import re
import sys
from pathlib import Path

import numpy as np
from pydrake.geometry.optimization import HPolyhedron, VPolytope
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable

from fall_diagram.landing import (
    ArmWorkspace,
    Polyhedron,
    dedupe_halfspaces,
    polyhedron_volume_centroid,
)
from fall_diagram.robot import HRP4_CHAINS, make_parser, models_package_xml

FORMAT = "fall_diagram.arm_workspace/1"
MODEL_URL = "package://fall_diagram_models/hrp4/hrp4.urdf"
COMMAND = "python -m fall_diagram.arm_workspace"
# the arm chains of the robot (one table: robot.HRP4_CHAINS)
ARM_JOINTS = {"right": HRP4_CHAINS["right_arm"], "left": HRP4_CHAINS["left_arm"]}
ARM_FRAMES = {"right": ("r_shoulder", "r_hand"), "left": ("l_shoulder", "l_hand")}
TORSO_FRAME = "torso"
DEFAULT_UNIFORM = 3000
DEFAULT_BOUNDARY = 3000
DEFAULT_SEED = 0
BOUNDARY_PROBABILITY = 0.3
DEFAULT_DIRECTIONS = 400
DEFAULT_STARTS = 2
ASCENT_ITERATIONS = 40
ROUND_DECIMALS = 7


def default_path() -> Path:
    """The installed data file, next to the model: models/hrp4/arm_workspace.json."""
    return models_package_xml().parent / "hrp4" / "arm_workspace.json"


def model_path() -> Path:
    return models_package_xml().parent / "hrp4" / "hrp4.urdf"


def model_sha256(path: Path | None = None) -> str:
    return hashlib.sha256(Path(path or model_path()).read_bytes()).hexdigest()


def load_arm_workspace(path: str | Path | None = None) -> ArmWorkspace:
    """The arm workspace polyhedra from the data file (default: ``default_path()``)."""
    path = Path(path) if path is not None else default_path()
    if not path.is_file():
        raise FileNotFoundError(f"no arm workspace data at {path}: run `{COMMAND}`")
    return ArmWorkspace.from_json(path)


def is_current(workspace: ArmWorkspace, path: Path | None = None) -> bool:
    """Whether the data was generated from the model file as it is now (same sha256)."""
    return workspace.metadata.get("model", {}).get("sha256") == model_sha256(path)


def load_plant(url: str = MODEL_URL):
    """A finalized continuous MultibodyPlant of the robot alone."""
    plant = MultibodyPlant(0.0)
    make_parser(plant).AddModelsFromUrl(url)
    plant.Finalize()
    return plant


def sample_configurations(
    lower: np.ndarray,
    upper: np.ndarray,
    n_uniform: int = DEFAULT_UNIFORM,
    n_boundary: int = DEFAULT_BOUNDARY,
    seed: int = DEFAULT_SEED,
    boundary_probability: float = BOUNDARY_PROBABILITY,
) -> np.ndarray:
    """Joint samples within [lower, upper], deterministic for a seed.

    Rows: the zero configuration (clipped to the limits; the arm hanging straight), every
    corner of the limit box, ``n_uniform`` uniform samples, and ``n_boundary`` samples where
    each joint is, with probability ``boundary_probability``, at one of its special values
    (lower limit, upper limit, or 0 when within the limits: the straight elbow), else
    uniform. The workspace boundary comes mostly from joints at such values (a stretched
    elbow, a shoulder at its limit), which uniform samples miss.
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    n = lower.size
    rng = np.random.default_rng(seed)
    zero = np.clip(np.zeros(n), lower, upper)
    corners = np.array(list(itertools.product(*zip(lower, upper))), dtype=float)
    uniform = lower + rng.random((n_uniform, n)) * (upper - lower)
    boundary = lower + rng.random((n_boundary, n)) * (upper - lower)
    special = np.stack([lower, upper, zero])  # (3, n)
    at_special = rng.random((n_boundary, n)) < boundary_probability
    which = rng.integers(0, 3, size=(n_boundary, n))
    boundary = np.where(at_special, special[which, np.arange(n)], boundary)
    return np.vstack([zero, corners, uniform, boundary])


def arm_limits(plant, arm: str) -> tuple[list[int], np.ndarray, np.ndarray]:
    """(position indices, lower, upper) of an arm's joints."""
    idx, lo, hi = [], [], []
    for name in ARM_JOINTS[arm]:
        j = plant.GetJointByName(name)
        idx.append(j.position_start())
        lo.append(j.position_lower_limits()[0])
        hi.append(j.position_upper_limits()[0])
    return idx, np.array(lo), np.array(hi)


class _ArmKinematics:
    """Hand point relative to the shoulder, in the torso frame, and its Jacobian wrt the
    arm joints, on a scratch context (the other joints at the context's values)."""

    def __init__(self, plant, arm: str, context=None):
        self.plant = plant
        self.context = context or plant.CreateDefaultContext()
        self.idx, self.lower, self.upper = arm_limits(plant, arm)
        self.shoulder, self.hand = (plant.GetFrameByName(f) for f in ARM_FRAMES[arm])
        self.torso = plant.GetFrameByName(TORSO_FRAME)
        self.q = plant.GetPositions(self.context).copy()
        # the shoulder frame is welded to the torso
        self.p_TS = plant.CalcRelativeTransform(
            self.context, self.torso, self.shoulder
        ).translation()

    def point(self, qa: np.ndarray) -> np.ndarray:
        self.q[self.idx] = qa
        self.plant.SetPositions(self.context, self.q)
        return (
            self.plant.CalcRelativeTransform(self.context, self.torso, self.hand).translation()
            - self.p_TS
        )

    def point_and_jacobian(self, qa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = self.point(qa)
        J = self.plant.CalcJacobianTranslationalVelocity(
            self.context, JacobianWrtVariable.kQDot, self.hand, np.zeros(3), self.torso, self.torso
        )
        return p, J[:, self.idx]


def hand_points(plant, arm: str, configurations: np.ndarray, context=None) -> np.ndarray:
    """(N, 3) hand points relative to the shoulder frame, in the torso frame, for each row
    of arm joint positions (ARM_JOINTS order); the other joints at the context's values."""
    kin = _ArmKinematics(plant, arm, context)
    return np.array([kin.point(qa) for qa in np.asarray(configurations, float)]).reshape(-1, 3)


def sphere_directions(n: int) -> np.ndarray:
    """n unit vectors spread over the sphere (Fibonacci lattice)."""
    i = np.arange(n) + 0.5
    polar = np.arccos(1.0 - 2.0 * i / n)
    azimuth = math.pi * (1.0 + math.sqrt(5.0)) * i
    return np.column_stack(
        [np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar), np.cos(polar)]
    )


def support_points(
    plant,
    arm: str,
    configurations: np.ndarray,
    points: np.ndarray,
    n_directions: int = DEFAULT_DIRECTIONS,
    starts: int = DEFAULT_STARTS,
    iterations: int = ASCENT_ITERATIONS,
    context=None,
) -> np.ndarray:
    """Extreme hand points of the workspace: for each of ``n_directions`` directions u,
    maximize u . p(q) over the joint-limit box by projected gradient ascent (gradient
    J^T u, adaptive step) from the ``starts`` samples best in that direction.

    The convex hull of the reachable set is the intersection of its support half-spaces
    {u . x <= max_q u . p(q)}; random samples under-estimate it where several joints must
    be at limits at once (e.g. the right hand reaching across the chest: shoulder roll and
    yaw at their limits, the elbow bent), by up to 5 cm with a few thousand samples.
    """
    kin = _ArmKinematics(plant, arm, context)
    lo, hi = kin.lower, kin.upper
    Q = np.asarray(configurations, float)
    P = np.asarray(points, float)
    out = []
    for u in sphere_directions(n_directions):
        for k in np.argsort(-(P @ u))[:starts]:
            qa = Q[k].copy()
            p, J = kin.point_and_jacobian(qa)
            f, step = float(u @ p), 0.3
            for _ in range(iterations):
                g = J.T @ u
                gn = float(np.linalg.norm(g))
                if gn < 1e-12:
                    break
                qn = np.clip(qa + step * g / gn, lo, hi)
                pn, Jn = kin.point_and_jacobian(qn)
                if float(u @ pn) > f + 1e-12:
                    qa, p, J, f = qn, pn, Jn, float(u @ pn)
                    step = min(1.5 * step, 1.0)
                else:
                    step *= 0.5
                    if step < 1e-4:
                        break
            out.append(p)
    return np.array(out).reshape(-1, 3)


def convex_polyhedron(points: np.ndarray, clip_A=None, clip_b=None) -> Polyhedron:
    """The convex hull of (N, 3) points, optionally intersected with {x: clip_A x <= clip_b}.

    Uses Drake's Qhull wrappers: VPolytope minimal representation -> HPolyhedron, add the
    clip rows, back to vertices, and once more to a minimal H-representation."""
    v = VPolytope(np.asarray(points, float).T).GetMinimalRepresentation()
    if clip_A is not None:
        h = HPolyhedron(v)
        A = np.vstack([h.A(), np.atleast_2d(clip_A)])
        b = np.concatenate([h.b(), np.atleast_1d(clip_b)])
        v = VPolytope(HPolyhedron(A, b)).GetMinimalRepresentation()
    h = HPolyhedron(v)
    V = v.vertices().T.copy()
    A, b = dedupe_halfspaces(h.A(), h.b())
    volume, centroid = polyhedron_volume_centroid(V, A, b)
    return Polyhedron(V, A, b, centroid, volume)


def _rounded(P: Polyhedron) -> Polyhedron:
    r = ROUND_DECIMALS
    return Polyhedron(
        np.round(P.vertices, r), np.round(P.A, r), np.round(P.b, r), np.round(P.centroid, r),
        round(P.volume, r),
    )  # fmt: skip


def compute_arm_workspace(
    plant=None,
    n_uniform: int = DEFAULT_UNIFORM,
    n_boundary: int = DEFAULT_BOUNDARY,
    seed: int = DEFAULT_SEED,
    n_directions: int = DEFAULT_DIRECTIONS,
    starts: int = DEFAULT_STARTS,
) -> ArmWorkspace:
    """Both arms' front/back polyhedra from the model (see the module docstring)."""
    plant = plant or load_plant()
    context = plant.CreateDefaultContext()
    polyhedra, info = {}, {}
    forward = np.array([1.0, 0.0, 0.0])
    for arm in ("right", "left"):
        _, lo, hi = arm_limits(plant, arm)
        Q = sample_configurations(lo, hi, n_uniform, n_boundary, seed)
        P = hand_points(plant, arm, Q, context)
        S = support_points(plant, arm, Q, P, n_directions, starts, context=context)
        all_points = np.vstack([P, S])
        front = convex_polyhedron(all_points, -forward, 0.0)  # x >= 0
        back = convex_polyhedron(all_points, forward, 0.0)  # x <= 0
        polyhedra[arm] = {"front": _rounded(front), "back": _rounded(back)}
        shoulder, hand = ARM_FRAMES[arm]
        info[arm] = {
            "joints": ARM_JOINTS[arm],
            "lower": lo.tolist(),
            "upper": hi.tolist(),
            "shoulder_frame": shoulder,
            "hand_frame": hand,
            "num_samples": len(P),
            "num_support_points": len(S),
            "num_samples_front": int(np.sum(P[:, 0] >= 0.0)),
            "num_samples_back": int(np.sum(P[:, 0] <= 0.0)),
            "max_reach": float(np.round(np.max(np.linalg.norm(all_points, axis=1)), 6)),
        }
    metadata = {
        "format": FORMAT,
        "description": (
            "HRP-4 arm reachable-workspace polyhedra (Samy et al. ICRA 2017, IV-B): hand point "
            "relative to the shoulder frame, in the torso frame (x forward, y left, z up); "
            "convex hull of the samples clipped by the coronal plane x = 0 into front "
            "(x >= 0) and back (x <= 0); A x <= b with unit rows; volume centroid."
        ),
        "command": COMMAND,
        "model": {
            "url": MODEL_URL,
            "file": "models/hrp4/hrp4.urdf",
            "sha256": model_sha256(),
            "mass": float(np.round(plant.CalcTotalMass(context), 6)),
        },
        "frames": {"expressed_in": TORSO_FRAME, "origin": "shoulder_frame", "point": "hand_frame"},
        "coronal_plane": "torso x = 0 through the shoulder frame origin",
        "sampling": {
            "zero": "the zero configuration (clipped to the limits)",
            "corners": "all 2^7 joint-limit corners",
            "uniform": int(n_uniform),
            "boundary": int(n_boundary),
            "boundary_probability": BOUNDARY_PROBABILITY,
            "boundary_values": "lower limit, upper limit, or 0 (within the limits), equally likely",
            "seed": int(seed),
            "generator": "numpy.random.default_rng",
            "support_directions": int(n_directions),
            "support_starts": int(starts),
            "support_iterations": ASCENT_ITERATIONS,
            "support": "per direction u (Fibonacci sphere), projected gradient ascent of "
            "u . p(q) within the joint limits from the best samples; the hull is of the "
            "samples and these support points",
        },
    }
    return ArmWorkspace(polyhedra, metadata, info)


_NUMBER_LIST = re.compile(r"\[\s*([-+0-9.eE]+(?:,\s*[-+0-9.eE]+)*)\s*\]")


def to_json_text(workspace: ArmWorkspace) -> str:
    """The data file's text: indented, each list of numbers (a point, a row) on one line."""
    text = json.dumps(workspace.to_dict(), indent=1)
    return (
        _NUMBER_LIST.sub(
            lambda m: "[" + ", ".join(x.strip() for x in m.group(1).split(",")) + "]", text
        )
        + "\n"
    )


def write_arm_workspace(workspace: ArmWorkspace, path: str | Path) -> Path:
    path = Path(path)
    path.write_text(to_json_text(workspace))
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m fall_diagram.arm_workspace",
        description="Regenerate the arm-workspace polyhedra data file from the HRP-4 model.",
    )
    ap.add_argument(
        "--output",
        type=Path,
        default=None,
        help="output file (default: models/hrp4/arm_workspace.json next to the model)",
    )
    ap.add_argument(
        "--uniform", type=int, default=DEFAULT_UNIFORM, help="uniform joint samples per arm"
    )
    ap.add_argument(
        "--boundary", type=int, default=DEFAULT_BOUNDARY, help="limit-biased joint samples per arm"
    )
    ap.add_argument("--seed", type=int, default=DEFAULT_SEED)
    ap.add_argument(
        "--directions",
        type=int,
        default=DEFAULT_DIRECTIONS,
        help="support directions (extreme points by gradient ascent)",
    )
    ap.add_argument(
        "--starts", type=int, default=DEFAULT_STARTS, help="ascent starts per direction"
    )
    args = ap.parse_args(argv)
    ws = compute_arm_workspace(
        n_uniform=args.uniform,
        n_boundary=args.boundary,
        seed=args.seed,
        n_directions=args.directions,
        starts=args.starts,
    )
    path = write_arm_workspace(ws, args.output or default_path())
    for arm, sides in ws.polyhedra.items():
        for side, p in sides.items():
            print(
                f"{arm:5s} {side:5s}: {p.vertices.shape[0]:4d} vertices, {p.A.shape[0]:4d} faces, "
                f"volume {p.volume:.4f} m^3, centroid {np.round(p.centroid, 3)}"
            )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
