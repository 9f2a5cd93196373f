"""Search of landing points (paper IV-B) and fall direction (IV-A, eq. 2): hand-made cases
with known answers, the arm-workspace data file, and the LeafSystem wrapper."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from fall_diagram.landing import (
    ArmWorkspace,
    StickModel,
    Surface,
    box_surfaces,
    closest_point,
    fall_direction,
    most_probable_impact_points,
    nearest_foot_base_point,
    pendulum_rotation_time,
    plan_landing,
    plan_landing_from_points,
    reach_in_time,
    surface_touched,
)
from fall_diagram.layouts import FALL_STATE, LANDING_HAND  # noqa: E402
from fall_diagram.systems.kinematics import Kinematics  # noqa: E402

# HRP-4's sole corners in its sole frames (the contact spheres' bottoms of models/hrp4;
# the diagram reads them from the robot, Robot.sole_points())
SOLE_CORNERS = {
    "r_sole": np.array([[0.09, 0.04, 0.0], [0.09, -0.06, 0.0], [-0.09, 0.04, 0.0],
                        [-0.09, -0.06, 0.0]]),
    "l_sole": np.array([[0.09, 0.06, 0.0], [0.09, -0.04, 0.0], [-0.09, 0.06, 0.0],
                        [-0.09, -0.04, 0.0]]),
}
X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])
Z = np.array([0.0, 0.0, 1.0])


def rect(name, x0, x1, y0, y1, z):
    """A horizontal rectangle [x0, x1] x [y0, y1] at height z, normal up."""
    return Surface.from_rectangle(
        name, [(x0 + x1) / 2, (y0 + y1) / 2, z], X, Y, x1 - x0, y1 - y0, friction=0.6
    )


# The reference case: base point at the origin, fall along +x, a shoulder 1 m above the
# axis (0.2 m to the right): its circle is p(theta) = (sin theta, -0.2, cos theta).
SHOULDER = np.array([0.0, -0.2, 1.0])


def reference_stick(shoulder=SHOULDER):
    return StickModel([0, 0, 0], shoulder, X)


# --- stick model ------------------------------------------------------------------------


def test_stick_axis_sign_and_circle():
    stick = reference_stick()
    np.testing.assert_allclose(stick.axis_W, Y, atol=1e-15)
    # a positive rotation moves the top towards d_f and down
    p = stick.rotate_point([0, 0, 1], 0.1)
    assert p[0] > 0 and p[2] < 1
    c = stick.shoulder_circle(SHOULDER)
    np.testing.assert_allclose(c.center_W, [0, -0.2, 0], atol=1e-15)
    assert c.radius == pytest.approx(1.0)
    for theta in (0.3, 1.2, 2.5):
        np.testing.assert_allclose(
            c.point(theta), [math.sin(theta), -0.2, math.cos(theta)], atol=1e-12
        )
        np.testing.assert_allclose(c.point(theta), stick.rotate_point(SHOULDER, theta), atol=1e-12)
    # a non-horizontal, non-unit d_f is projected; a diagonal fall has the diagonal axis
    s = StickModel([1, 2, 0], [1, 2, 1.3], [2, 2, -5])
    np.testing.assert_allclose(s.d_f_W, [2**-0.5, 2**-0.5, 0], atol=1e-15)
    np.testing.assert_allclose(s.axis_W, [-(2**-0.5), 2**-0.5, 0], atol=1e-15)
    assert s.length == pytest.approx(1.3)
    with pytest.raises(ValueError):
        StickModel([0, 0, 0], [0, 0, 1], [0, 0, 1])  # vertical d_f: no fall plane


def test_mpip_floor_and_table_analytic_angles():
    circle = reference_stick().shoulder_circle(SHOULDER)
    floor = rect("floor", -5, 5, -5, 5, 0.0)
    table = rect("table", 0.5, 1.0, -0.5, 0.5, 0.7)
    high = rect("high", -5, 5, -5, 5, 1.5)  # above the shoulder: missed
    mp = most_probable_impact_points(circle, [floor, table, high])
    assert [m.surface_index for m in mp] == [0, 1]
    assert mp[0].angle == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(mp[0].mpip_W, [1.0, -0.2, 0.0], atol=1e-12)
    # cos theta = 0.7 forward only (theta = -acos 0.7 is behind)
    assert mp[1].angle == pytest.approx(math.acos(0.7))
    np.testing.assert_allclose(mp[1].mpip_W, [math.sqrt(1 - 0.49), -0.2, 0.7], atol=1e-12)


def test_mpip_forward_only_and_first_crossing():
    circle = reference_stick().shoulder_circle(SHOULDER)
    # wall ahead facing the robot (normal -x) at x = 0.5: crossings at pi/6 and 5pi/6
    ahead = Surface.from_rectangle("ahead", [0.5, 0, 0.5], Z, Y, 2, 2)
    np.testing.assert_allclose(ahead.normal_W, -X)
    # wall behind (normal +x) at x = -0.5: reached only after pi + pi/6
    behind = Surface.from_rectangle("behind", [-0.5, 0, 0.5], Y, Z, 2, 2)
    np.testing.assert_allclose(behind.normal_W, X)
    mp = most_probable_impact_points(circle, [ahead, behind])
    assert len(mp) == 1 and mp[0].surface_name == "ahead"
    assert mp[0].angle == pytest.approx(math.pi / 6)
    np.testing.assert_allclose(mp[0].mpip_W, [0.5, -0.2, math.cos(math.pi / 6)], atol=1e-12)


def test_mpip_tilted_stick():
    # shoulder already leaning forward: beta = atan2(0.3, 0.9) from vertical
    sh = np.array([0.3, -0.2, 0.9])
    circle = reference_stick(sh).shoulder_circle(sh)
    R, beta = math.hypot(0.3, 0.9), math.atan2(0.3, 0.9)
    mp = most_probable_impact_points(
        circle, [rect("floor", -5, 5, -5, 5, 0), rect("t", -5, 5, -5, 5, 0.7)]
    )
    assert mp[0].angle == pytest.approx(math.pi / 2 - beta)
    np.testing.assert_allclose(mp[0].mpip_W, [R, -0.2, 0], atol=1e-12)
    assert mp[1].angle == pytest.approx(math.acos(0.7 / R) - beta)


def test_mpip_diagonal_fall():
    d = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    p0 = np.array([0.5, -0.3, 0.0])
    lateral = np.cross(Z, d)  # the stick axis
    sh = p0 + 1.2 * Z + 0.17 * lateral
    stick = StickModel(p0, sh, d)
    mp = most_probable_impact_points(stick.shoulder_circle(sh), [rect("floor", -5, 5, -5, 5, 0)])
    np.testing.assert_allclose(mp[0].mpip_W, p0 + 1.2 * d + 0.17 * lateral, atol=1e-12)


# --- BIP ----------------------------------------------------------------------------------


def test_bip_inside_and_outside():
    circle = reference_stick().shoulder_circle(SHOULDER)
    inside = rect("inside", 0.5, 1.0, -0.5, 0.5, 0.7)
    edge = rect("edge", 1.0, 1.5, -0.5, 0.5, 0.7)
    corner = rect("corner", 1.0, 1.5, 0.0, 0.5, 0.7)
    floor = rect("floor", 2.5, 3.5, -0.5, 0.5, 0.0)
    mp = most_probable_impact_points(circle, [inside, edge, corner, floor])
    surfaces = [inside, edge, corner, floor]
    bips = {m.surface_name: closest_point(surfaces[m.surface_index], m.mpip_W) for m in mp}
    x7 = math.sqrt(1 - 0.49)
    np.testing.assert_allclose(bips["inside"], [x7, -0.2, 0.7], atol=1e-12)  # BIP == MPIP
    np.testing.assert_allclose(bips["edge"], [1.0, -0.2, 0.7], atol=1e-12)
    np.testing.assert_allclose(bips["corner"], [1.0, 0.0, 0.7], atol=1e-12)
    np.testing.assert_allclose(bips["floor"], [2.5, -0.2, 0.0], atol=1e-12)
    # off-plane query points project first
    np.testing.assert_allclose(closest_point(inside, [0.7, 0.1, 3.0]), [0.7, 0.1, 0.7])


def test_box_surfaces_outward_normals():
    from pydrake.math import RigidTransform, RotationMatrix

    X_WB = RigidTransform(RotationMatrix.MakeZRotation(math.pi / 2), [1.0, 0.0, 0.35])
    size = np.array([0.6, 1.0, 0.7])
    faces = box_surfaces("table", X_WB, size, friction=0.5)
    assert [f.name for f in faces] == [
        f"table/{k}" for k in ("top", "front", "back", "left", "right")
    ]
    R = X_WB.rotation().matrix()
    expected = {"top": (R[:, 2], 0.35), "front": (R[:, 0], 0.3), "back": (-R[:, 0], 0.3),
                "left": (R[:, 1], 0.5), "right": (-R[:, 1], 0.5)}  # fmt: skip
    for f in faces:
        n, half = expected[f.name.split("/")[1]]
        np.testing.assert_allclose(f.normal_W, n, atol=1e-12)
        np.testing.assert_allclose(f.centroid_W, X_WB.translation() + half * n, atol=1e-12)
        assert f.friction == 0.5
    top = faces[0]
    np.testing.assert_allclose(sorted(np.ptp(top.vertices_W, axis=0)), [0.0, 0.6, 1.0], atol=1e-12)
    assert len(box_surfaces("b", np.eye(4), size, faces=("bottom",))) == 1
    with pytest.raises(ValueError):  # clockwise polygon
        Surface("cw", top.vertices_W[::-1], top.normal_W)


def test_surface_touched_is_the_nearest_face_within_reach():
    """A contact's face: the nearest polygon within reach, so a hand at a wall's side gets
    the wall's horizontal normal and a hand on the floor at its foot the floor's."""
    floor = rect("floor", -5, 5, -5, 5, 0.0)
    X = np.eye(4)
    X[:3, 3] = [0.85, 0.0, 1.0]
    wall = box_surfaces("wall", X, [0.1, 3.0, 2.0])
    faces = [floor] + wall
    on_wall = surface_touched(faces, [0.77, 0.1, 1.1])  # 3 cm off the back face, at 1.1 m
    assert on_wall.name == "wall/back"
    np.testing.assert_allclose(on_wall.normal_W, [-1.0, 0.0, 0.0], atol=1e-12)
    assert surface_touched(faces, [0.5, 0.0, 0.03]).name == "floor"
    # in the corner the nearer plane wins
    assert surface_touched(faces, [0.78, 0.0, 0.05]).name == "wall/back"
    assert surface_touched(faces, [0.6, 0.0, 0.02]).name == "floor"
    assert surface_touched(faces, [0.5, 0.0, 0.5]) is None  # nothing within 0.1 m
    assert surface_touched(faces, [0.5, 0.0, 0.5], reach=0.4).name == "wall/back"  # 0.3 m


# --- selection ----------------------------------------------------------------------------

# Shoulders 1 m above the axis at y = -+0.2: the mid-shoulder stick is upright.
SHOULDERS = {"r_hand": np.array([0.0, -0.2, 1.0]), "l_hand": np.array([0.0, 0.2, 1.0])}
# A: table top at 0.7 starting at x = 0.8 (MPIP x = 0.714 -> BIP 0.086 away, high)
# C: floor patch starting at x = 1.04 (MPIP x = 1.0 -> BIP 0.04 away, low)
TABLE_A = rect("A", 0.8, 1.0, -1, 1, 0.7)
FLOOR_C = rect("C", 1.04, 2.0, -1, 1, 0.0)


def cube(h_front, h_back=None):
    h_back = h_front if h_back is None else h_back
    return ArmWorkspace.boxes([0, -h_front, -h_front], [2 * h_front, h_front, h_front],
                              [-2 * h_back, -h_back, -h_back], [0, h_back, h_back])  # fmt: skip


def plan(ws, d_f=X, R_WT=None, front=None, **kw):
    R_WT = np.eye(3) if R_WT is None else R_WT
    return plan_landing_from_points(
        [0, 0, 0], SHOULDERS, d_f, [TABLE_A, FLOOR_C], ws, R_WT, front, **kw
    )


def test_highest_admissible_bip_wins():
    p = plan(cube(0.3))  # both BIPs inside the big polyhedron
    for hp in p.hands.values():
        assert {c.surface_name: c.inside for c in hp.candidates} == {"A": True, "C": True}
        assert hp.surface_name == "A" and hp.admissible and hp.front
        assert hp.distance == pytest.approx(0.8 - math.sqrt(0.51))
        assert hp.bip_W[2] == pytest.approx(0.7)
    # only the near one admissible: it wins although lower
    p = plan(cube(0.05))
    assert all(hp.surface_name == "C" and hp.admissible for hp in p.hands.values())


def test_fallback_nearest_bip_when_none_admissible():
    p = plan(cube(0.02))
    for hp in p.hands.values():
        assert not any(c.inside for c in hp.candidates)
        assert hp.surface_name == "C" and not hp.admissible
        assert hp.distance == pytest.approx(0.04)
    v = p.vector()
    assert v.shape == (2 * LANDING_HAND.size + 6,)
    assert v[0] == 1 and v[7] == 0 and v[8] == 1
    # the trailing paper BIPs are the BIPs (no time-reachable rule here)
    np.testing.assert_array_equal(v[18:21], v[4:7])
    np.testing.assert_array_equal(v[21:24], v[13:16])


def test_front_back_polyhedron_choice():
    ws = cube(0.3, 0.02)  # big front polyhedron, tiny back one
    p = plan(ws)  # torso faces d_f: front fall
    assert p.front and all(
        hp.front and hp.surface_name == "A" and hp.admissible for hp in p.hands.values()
    )
    R_back = np.diag([-1.0, -1.0, 1.0])  # torso facing -x, falling along +x: back fall
    p = plan(ws, R_WT=R_back)
    assert not p.front
    assert all(
        not hp.front and hp.surface_name == "C" and not hp.admissible for hp in p.hands.values()
    )
    p = plan(ws, R_WT=R_back, front=True)  # forced
    assert p.front and all(hp.surface_name == "A" and hp.admissible for hp in p.hands.values())
    # "torso" orientation equals the fall-aligned frame for an upright torso facing d_f
    a, b = plan(ws), plan(ws, orientation="torso")
    for h in a.hands:
        assert [c.inside for c in a.hands[h].candidates] == [
            c.inside for c in b.hands[h].candidates
        ]


def test_no_surface_hit():
    p = plan_landing_from_points([0, 0, 0], SHOULDERS, X, [rect("high", -5, 5, -5, 5, 2.0)],
                                 cube(0.3), np.eye(3))  # fmt: skip
    hp = p.hands["r_hand"]
    assert hp.surface_index == -1 and not hp.found and np.all(np.isnan(hp.mpip_W))
    assert p.vector()[0] == -1


def test_base_point_nearest_foot_point():
    pts = np.array([[0.1, 0.0, 0.0], [0.3, 0.1, 0.002], [0.3, -0.1, 0.0], [0.5, 0.0, 0.2]])
    np.testing.assert_allclose(nearest_foot_base_point(pts, X), [0.3, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(nearest_foot_base_point(pts, -X), [0.1, 0.0, 0.0], atol=1e-12)


# --- fall direction (eq. 2) ---------------------------------------------------------------


def test_fall_direction_eq2():
    d = fall_direction([1.0, 1.0, 0.5], [0.0, 0.0, 0.9])
    np.testing.assert_allclose(d, [2**-0.5, 2**-0.5, 0.0], atol=1e-15)
    np.testing.assert_allclose(
        fall_direction([0.1, -0.2, 0.3], [0.4, 0.2, 0.8]), [-0.6, -0.8, 0.0], atol=1e-12
    )
    # no horizontal displacement: the previous direction, or None
    assert fall_direction([0, 0, 0.5], [0, 0, 0.9]) is None
    np.testing.assert_allclose(fall_direction([0, 0, 0.5], [0, 0, 0.9], previous=[0, 2, 0.3]), Y)
    # gravity along -y: the plane normal to gravity is x-z
    np.testing.assert_allclose(
        fall_direction([0, 5, 1], [0, 0, 0], gravity_W=[0, -9.81, 0]), Z, atol=1e-15
    )


# --- arm workspace data -------------------------------------------------------------------


@functools.cache
def hrp4_plant():
    from fall_diagram.arm_workspace import load_plant

    return load_plant()


def test_arm_workspace_data_file():
    from fall_diagram.arm_workspace import (
        ARM_JOINTS,
        arm_limits,
        hand_points,
        is_current,
        load_arm_workspace,
        sample_configurations,
    )  # fmt: skip

    ws = load_arm_workspace()
    assert ws.metadata["command"] == "python -m fall_diagram.arm_workspace"
    assert is_current(ws), (
        "models/hrp4/arm_workspace.json is stale: run python -m fall_diagram.arm_workspace"
    )
    plant = hrp4_plant()
    sampling = ws.metadata["sampling"]
    reach = 0.283 + 0.234 + 0.1  # upper arm + forearm + wrist-to-hand
    for arm in ("right", "left"):
        assert ws.arm_info[arm]["joints"] == ARM_JOINTS[arm]
        _, lo, hi = arm_limits(plant, arm)
        Q = sample_configurations(
            lo, hi, sampling["uniform"], sampling["boundary"], sampling["seed"]
        )
        P = hand_points(plant, arm, Q)
        assert len(P) == ws.arm_info[arm]["num_samples"]
        front, back = ws.polyhedra[arm]["front"], ws.polyhedra[arm]["back"]
        assert np.all(front.contains(P[P[:, 0] >= 0], tol=1e-6))
        assert np.all(back.contains(P[P[:, 0] <= 0], tol=1e-6))
        # coverage: fresh samples are at most ~1 cm outside (the hull is of finitely many
        # support points; measured 4-8 mm)
        Pf = hand_points(plant, arm, sample_configurations(lo, hi, 1000, 1000, seed=7))
        for poly, m in ((front, Pf[:, 0] >= 0), (back, Pf[:, 0] <= 0)):
            assert np.max(Pf[m] @ poly.A.T - poly.b) < 0.012
        assert np.min(front.vertices[:, 0]) >= -1e-9 and np.max(back.vertices[:, 0]) <= 1e-9
        assert (
            np.max(np.linalg.norm(np.vstack([front.vertices, back.vertices]), axis=1))
            <= reach + 1e-6
        )
        for poly, sign in ((front, 1), (back, -1)):
            assert np.all(poly.A @ poly.centroid < poly.b - 0.02)  # well inside
            assert sign * poly.centroid[0] > 0.1
            assert poly.volume > 0.1
            np.testing.assert_allclose(np.linalg.norm(poly.A, axis=1), 1.0, atol=1e-9)
        # the right arm's workspace lies mostly to the right of its shoulder, and vice versa
        assert (front.centroid[1] < 0) == (arm == "right")
        # the arm hanging straight down (zero configuration) is on the coronal plane
        p0 = hand_points(plant, arm, np.zeros((1, 7)))[0]
        np.testing.assert_allclose(p0, [0, 0, -reach], atol=1e-9)
        assert front.contains(p0, 1e-6) and back.contains(p0, 1e-6)
    # both arms mirror each other (the model is symmetric; the samples are not)
    r, lft = ws.polyhedra["right"]["front"], ws.polyhedra["left"]["front"]
    assert r.volume == pytest.approx(lft.volume, rel=0.03)


# --- LeafSystem ---------------------------------------------------------------------------


def tilted_standing_state(plant, tilt=0.2):
    """HRP-4 at zero joint positions, soles on z = 0, pitched forward by ``tilt`` about the
    toe line (x = 0.09 in the sole frames)."""
    from pydrake.math import RigidTransform, RotationMatrix

    ctx = plant.CreateDefaultContext()
    z0 = -plant.GetFrameByName("r_sole").CalcPoseInWorld(ctx).translation()[2]
    toe = np.array([0.09, 0.0, 0.0])
    X_tilt = (
        RigidTransform(toe)
        @ RigidTransform(RotationMatrix.MakeYRotation(tilt))
        @ RigidTransform(-toe)
    )
    plant.SetFreeBodyPose(ctx, plant.GetBodyByName("body"), X_tilt @ RigidTransform([0, 0, z0]))
    return ctx


def test_landing_point_search_system():
    from fall_diagram.arm_workspace import load_arm_workspace
    from fall_diagram.systems.landing_search import LandingPointSearch

    plant = hrp4_plant()
    ws = load_arm_workspace()
    floor = rect("floor", -5, 5, -5, 5, 0.0)
    ctx = tilted_standing_state(plant)
    system = LandingPointSearch(plant, [floor], ws, foot_points=SOLE_CORNERS)
    assert [system.get_input_port(i).get_name() for i in range(2)] == [
        "kinematics", "fall_state"]
    assert [system.get_output_port(i).get_name() for i in range(2)] == [
        "landing_plan",
        "landing_vector",
    ]
    sc = system.CreateDefaultContext()
    kinematics = Kinematics(plant)
    kinematics.update(plant.GetPositionsAndVelocities(ctx))
    system.GetInputPort("kinematics").FixValue(sc, kinematics)
    system.GetInputPort("fall_state").FixValue(sc, FALL_STATE.defaults())
    assert system.plan(sc) is None
    assert not system.GetOutputPort("landing_plan").Eval(sc)
    v = system.GetOutputPort("landing_vector").Eval(sc)
    assert v.shape == (24,) and v[0] == -1 and v[9] == -1

    system.GetInputPort("fall_state").FixValue(sc, FALL_STATE.pack(detected=1.0, t_d=0.1,
                                                                   d_f=[1.0, 0.0, 0.0]))
    p = system.plan(sc)
    assert p is not None and p.front
    np.testing.assert_allclose(p.p0_W, [0.09, 0.0, 0.0], atol=1e-9)  # toe line midpoint
    np.testing.assert_allclose(p.axis_W, Y, atol=1e-12)
    for hand, side in (("r_hand", -1), ("l_hand", 1)):
        hp = p.hands[hand]
        assert hp.front and hp.surface_name == "floor" and hp.admissible
        assert abs(hp.mpip_W[2]) < 1e-9  # on the floor plane
        assert hp.mpip_W[0] > 0.09 + 1.0  # ahead of the toes, about a shoulder height
        assert side * hp.mpip_W[1] > 0.1
        np.testing.assert_allclose(hp.bip_W, hp.mpip_W, atol=1e-12)  # inside the floor
    v = system.GetOutputPort("landing_vector").Eval(sc)
    np.testing.assert_allclose(v, p.vector())
    # the same plan from plan_landing directly
    direct = plan_landing(plant, ctx, [floor], X, ws, foot_points=SOLE_CORNERS,
                          ground_height=0.0)
    np.testing.assert_allclose(direct.hands["l_hand"].mpip_W, p.hands["l_hand"].mpip_W)


# --- the time-reachable BIP ------------------------------------------------------------


def _pendulum_time_by_integration(phi0, omega0, dtheta, g, length, dt=1e-5):
    """The same time by integrating phi'' = (g / l) sin phi with small explicit steps."""
    phi, w, t = phi0, omega0, 0.0
    while phi < phi0 + dtheta:
        w += (g / length) * math.sin(phi) * dt
        phi += w * dt
        t += dt
    return t


@pytest.mark.parametrize("phi0, omega0, dtheta", [(0.2, 0.5, 0.8), (0.05, 1.5, 1.2),
                                                 (0.6, 0.0, 0.5)])
def test_pendulum_rotation_time_matches_integration(phi0, omega0, dtheta):
    t = pendulum_rotation_time(phi0, omega0, dtheta, 9.81, 0.8, steps=64)
    assert t == pytest.approx(_pendulum_time_by_integration(phi0, omega0, dtheta, 9.81, 0.8),
                              rel=2e-3)


def test_pendulum_rotation_time_limits():
    assert pendulum_rotation_time(0.3, 1.0, 0.0, 9.81, 0.8) == 0.0
    # a body swinging back counts as momentarily still
    assert pendulum_rotation_time(0.3, -1.0, 0.5, 9.81, 0.8) == pytest.approx(
        pendulum_rotation_time(0.3, 0.0, 0.5, 9.81, 0.8))
    # leaning back, too slow to pass the vertical: never gets there
    assert pendulum_rotation_time(-0.3, 0.1, 0.6, 9.81, 0.8) == math.inf


def _wall_case(arm_speed, elapsed=0.0, com_speed=0.5):
    """An upright robot (shoulders 1.3 m up) falling forward (+x) towards a wall 0.6 m
    ahead, arms hanging 0.5 m; the CoM 0.8 m up, moving forward at com_speed."""
    wall = Surface.from_rectangle("wall", [0.6, 0.0, 1.0], Z, Y, 2.0, 3.0)  # normal -x
    shoulders = {"r_hand": np.array([0.0, -0.2, 1.3]), "l_hand": np.array([0.0, 0.2, 1.3])}
    paper = plan_landing_from_points([0, 0, 0], shoulders, X, [wall], cube(2.0), np.eye(3))
    arms = {h: -Z for h in shoulders}
    moved = reach_in_time(paper, [wall], shoulders, arms, {h: 0.5 for h in shoulders},
                          [0.0, 0.0, 0.8], [com_speed, 0.0, 0.0], elapsed, arm_speed,
                          (0.0, 0.0, -9.81))
    return wall, shoulders, paper, moved


def test_reach_in_time_keeps_a_reachable_bip():
    _, _, paper, moved = _wall_case(arm_speed=1e3)
    for h, hp in moved.hands.items():
        assert not hp.reach_limited
        np.testing.assert_array_equal(hp.bip_W, paper.hands[h].bip_W)


def test_reach_in_time_moves_an_unreachable_bip_down_the_wall():
    wall, shoulders, paper, slow = _wall_case(arm_speed=1e-4)
    _, _, _, fast = _wall_case(arm_speed=3.0)
    for h, hp in slow.hands.items():
        assert hp.reach_limited
        np.testing.assert_allclose(hp.paper_bip_W, paper.hands[h].bip_W)
        assert abs(wall.signed_distance_to_plane(hp.bip_W)) < 1e-9
        # an arm that can hardly turn lands where its hanging hand's circle meets the wall:
        # the hand 0.5 m below the shoulder, on the circle about the base's axis (y)
        q = shoulders[h] - 0.5 * Z
        r = math.hypot(q[0], q[2])
        assert hp.bip_W[2] == pytest.approx(math.sqrt(r * r - 0.6 * 0.6), abs=2e-3)
        assert hp.bip_W[1] == pytest.approx(q[1])
        # a faster arm reaches higher, still below the paper's shoulder-circle BIP
        assert hp.bip_W[2] < fast.hands[h].bip_W[2] < paper.hands[h].bip_W[2]
    # the time since the detection counts towards the turn
    _, _, _, later = _wall_case(arm_speed=3.0, elapsed=0.1)
    assert later.hands["r_hand"].bip_W[2] > fast.hands["r_hand"].bip_W[2]


def test_front_or_back_is_the_nearer_torso_target_even_when_the_torso_tips():
    """`is_front_fall`: front when the torso's lateral axis y is nearer up x d_f than its
    opposite. Upright, that is the forward axis x pointing along d_f (every heading); a
    torso tipped far into a sideways fall, its x nearly vertical and its horizontal part
    across d_f, keeps the choice its y gives (the old rule, x . d_f > 0, flipped there
    just before the hands landed)."""
    from fall_diagram.landing import is_front_fall

    d_f = np.array([0.0, 1.0, 0.0])
    for yaw in np.linspace(-np.pi, np.pi, 37):
        c, s = np.cos(yaw), np.sin(yaw)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        if abs(R[:, 0] @ d_f) > 1e-9:
            assert is_front_fall(R, d_f) == bool(R[:, 0] @ d_f > 0), yaw
    # a sideways fall 12 ms before the hands land (push 600 N along +y): x points down,
    # its horizontal part along world x, and y is 0.59 rad from the front target -x
    x = np.array([0.48, -0.01, -0.88])
    y = np.array([-0.83, 0.32, -0.45])
    x /= np.linalg.norm(x)
    y = y - (y @ x) * x
    y /= np.linalg.norm(y)
    R = np.column_stack([x, y, np.cross(x, y)])
    assert R[:, 0] @ d_f < 0  # the forward axis alone would call it a back fall
    assert is_front_fall(R, d_f)
    assert not is_front_fall(R, -d_f)
