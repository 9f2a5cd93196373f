"""The pre-impact stage (paper IV-C): reshaping tasks in the whole-body QP, integrated into
the references that the stiff PD tracks.

From the fall's detection on, every control tick: the landing plan's BIPs, the fall
direction and the robot's state give the task targets (vector orientation of the torso,
hands' positions in their surfaces' frames, relative distance of the two hands to their
surfaces, bent-knee posture, optionally the CoM); the pre-impact QP returns joint
accelerations; they are integrated over one control period from the measured state into
q_ref, v_ref for the motors that have not touched yet.
"""


import numpy as np

from fall_diagram.config import ReshapingConfig
from fall_diagram.landing import HANDS, closest_point, on_touched_face
from fall_diagram.preimpact_qp import PreImpactQp, geometry_pairs_by_name
from fall_diagram.qp_core import ContactPoint
from fall_diagram.tasks import (
    Plane,
    PlaneClearanceDamperTask,
    PostureTask,
    ReachDirectionTask,
    RelativeDistanceTask,
    SelectedJointsTask,
    SurfacePositionTask,
    VectorOrientationTask,
    reachable_orientation_target,
    vector_orientation_targets,
)


def touching_sole_points(robot, ctx, sole_points: dict[int, list[ContactPoint]],
                         soles_touching: list[int], floor_height: float,
                         contact_height: float) -> list[ContactPoint]:
    """The corners of the touching soles that are on the floor now, closer to it than
    contact_height (a foot that tips over its toes keeps only its toe corners: a QP must
    not hold the heels)."""
    plant = robot.plant
    points = []
    for k in soles_touching:
        for p in sole_points.get(k, []):
            frame = plant.GetFrameByName(p.body_name, robot.model_instance)
            p_W = frame.CalcPoseInWorld(ctx) @ np.asarray(p.p_BC)
            if p_W[2] - floor_height < contact_height:
                points.append(p)
    return points


def torque_references(robot, q: np.ndarray, v: np.ndarray, sol, kp: np.ndarray,
                      kd: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """(q_ref, v_ref) per motor that make the PD (kp, kd) give a whole-body QP's torque
    tau* at the tick: v_ref = v + qdd T (the velocity one control period ahead) and
    q_ref = q + (tau* - Kd (v_ref - v)) / Kp, so that the PD's command starts inside the
    QP's torque limits instead of saturating on a reference one period ahead."""
    qdd = sol.qdd[robot.v_index]
    tau = sol.tau[robot.actuator_index]
    v_ref = v + qdd * period
    q_ref = q + (tau - kd * (v_ref - v)) / np.maximum(kp, 1e-9)
    return q_ref, v_ref


class Reshaper:
    """Owns the tasks and the PreImpactQp; one `step` per control tick while falling.

    Pure math on a plant context holding the measured state (the diagram's shared
    kinematics snapshot): no state of its own beyond the QP's warm starts and
    self-collision damping (``reset``)."""

    def __init__(self, robot, config: ReshapingConfig, q_init: np.ndarray, period: float,
                 sole_points: dict[int, list[ContactPoint]], surfaces: list,
                 contact_threshold: float, kp: np.ndarray, kd: np.ndarray,
                 floor_height: float, landed_points: dict[int, list[ContactPoint]] | None = None,
                 contact_faces=()):
        self.robot = robot
        # with config.landed_contacts: impact body number -> its contact points (the
        # bodies other than soles), and every face they can touch (for the normals)
        self.landed_points = dict(landed_points or {})
        self.contact_faces = list(contact_faces)
        self.kp = np.asarray(kp, dtype=float)
        self.kd = np.asarray(kd, dtype=float)
        self.floor_height = float(floor_height)
        self.surfaces = list(surfaces)
        self.contact_threshold = float(contact_threshold)
        self.config = config
        self.period = period
        self.sole_points = sole_points  # impact body number -> its contact points
        plant = robot.plant
        self.qp = PreImpactQp(plant, config.qp, control_period=period)
        c = config
        q_post = np.array(q_init, dtype=float)
        for side in ("R", "L"):
            for joint, share in (("KNEE_P", 1.0), ("HIP_P", -0.5), ("ANKLE_P", -0.5)):
                i = robot.motor(f"{side}_{joint}")
                q_post[i] = np.clip(share * c.knee_bend, robot.lower[i] + 0.05,
                                    robot.upper[i] - 0.05)
        self.q_posture = q_post
        posture_by_joint = {robot.model_name(m): q for m, q in zip(robot.motors, q_post)}
        self.posture = PostureTask(posture_by_joint, name="posture",
                                   weight=c.posture_weight, kp=c.posture_kp)
        # after the landing: qdd* = -kv v on every motor (kp 0, so its target is unused)
        self.landed_brake = PostureTask(posture_by_joint, name="landed_brake",
                                        weight=c.landed_brake_weight, kp=0.0,
                                        kv=c.landed_brake_kv)
        torso = robot.frame("torso")
        # after the landing (config.landed_brake_torso_kv > 0): the torso's turn brakes
        # too, u_dot* = -kv u_dot for its lateral axis (kp 0: no target)
        self.landed_torso_brake = VectorOrientationTask(
            torso, [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], name="landed_torso_brake",
            weight=c.landed_brake_weight, kp=0.0, kv=c.landed_brake_torso_kv)
        self.orientation = VectorOrientationTask(
            torso, [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], name="torso_orientation",
            weight=c.orientation_weight, kp=c.orientation_kp)
        floor = Plane.from_point_normal([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
        self.hand_tasks = {
            h: SurfacePositionTask(robot.frame(h), [0.0, 0.0, 0.0], floor, name=f"{h}_position",
                                   weight=c.hand_position_weight, kp=c.hand_position_kp)
            for h in HANDS
        }
        world = robot.plant.world_frame()
        self.clearance_tasks = {
            h: RelativeDistanceTask(
                robot.frame(h), [0.0, 0.0, 0.0], floor, world, [0.0, 0.0, 0.0], floor,
                name=f"{h}_clearance", weight=c.clearance_weight, kp=c.clearance_kp)
            for h in HANDS
        }
        self.wall_approach_tasks = {}
        self.reach_tasks = {}
        self.shoulders = {}  # hand -> its shoulder frame (the reach task's base)
        self.hand_motors = {}  # hand -> its chain's motors (landed once all are released)
        for spec in robot.impact_bodies:
            if spec.name not in HANDS:
                continue
            self.shoulders[spec.name] = robot.frame(spec.name.replace("hand", "shoulder"))
            self.hand_motors[spec.name] = {robot.motor(m) for m in spec.motors}
            arm = [int(robot.v_index[robot.motor(m)]) for m in spec.motors]
            to_plane = RelativeDistanceTask(
                robot.frame(spec.name), [0.0, 0.0, 0.0], floor, world, [0.0, 0.0, 0.0],
                floor, name=f"{spec.name}_to_wall")
            self.wall_approach_tasks[spec.name] = SelectedJointsTask(
                to_plane, arm, name=f"{spec.name}_wall_approach",
                weight=c.wall_approach_weight, kp=c.wall_approach_kp)
            reach = ReachDirectionTask(robot.frame(spec.name), self.shoulders[spec.name],
                                       name=f"{spec.name}_to_bip")
            self.reach_tasks[spec.name] = SelectedJointsTask(
                reach, arm, name=f"{spec.name}_reach", weight=c.reach_weight,
                kp=c.reach_kp)
        head = dict(robot.guard_bodies)["head"].body_frame()

        def head_dampers(plane, tag: str) -> list:
            # one stopping damper per head collision sphere (the model's) against a plane
            return [PlaneClearanceDamperTask(
                head, sphere.p_BS, plane, radius=sphere.radius,
                interaction_distance=c.head_clearance_interaction_distance,
                safety_distance=c.head_clearance_safety_distance,
                name=f"head_{tag}_clearance_{i}", weight=c.head_clearance_weight)
                for i, sphere in enumerate(robot.contact_spheres.get("head", []))]

        self.head_dampers = head_dampers(floor, "wall")  # its plane: set per tick
        self.head_floor_dampers = head_dampers(
            Plane.from_point_normal([0.0, 0.0, self.floor_height], [0.0, 0.0, 1.0]),
            "floor") if c.head_clearance_floor else []
        self.distance = RelativeDistanceTask(
            robot.frame("r_hand"), [0.0, 0.0, 0.0], floor,
            robot.frame("l_hand"), [0.0, 0.0, 0.0], floor, name="hands_relative_distance",
            weight=c.relative_distance_weight, kp=c.relative_distance_kp)
        self.pairs = []

    def reset(self) -> None:
        """A new simulation: forget the QP's warm starts and damping state."""
        self.qp.reset()

    def set_geometry_pairs(self, inspector) -> None:
        """Resolves the configured self-collision pairs in the scene graph (ValueError
        naming the geometry when one is missing)."""
        names = [(self._geometry_name(a), self._geometry_name(b))
                 for a, b in self.config.self_collision_pairs]
        self.pairs = geometry_pairs_by_name(inspector, names)

    def _geometry_name(self, name: str) -> str:
        # "<link>_<tag>": map the link part through the model's name map
        plant, instance = self.robot.plant, self.robot.model_instance
        for link in sorted(self.robot.name_map, key=len, reverse=True):
            if name.startswith(link + "_") and plant.HasBodyNamed(
                    self.robot.model_name(link), instance):
                return self.robot.model_name(link) + name[len(link):]
        return name

    def tasks_for(self, ctx, d_f: np.ndarray, plan, landed: bool = False,
                  landed_hands=()) -> list:
        """Task targets for this tick (IV-C) from the fall direction and the landing plan;
        ctx: a plant context holding the state; landed: a chain is in its post-impact
        stage (config.landed_brake_*); landed_hands: the hands whose chains are (their
        landing tasks end there with config.end_hand_tasks_at_landing)."""
        ended = set(landed_hands) if self.config.end_hand_tasks_at_landing else set()
        R_WT = self.robot.frame("torso").CalcPoseInWorld(ctx).rotation()
        front = self.config.front
        if front is None and plan:
            front = plan.front
        u_B, u_target = vector_orientation_targets(d_f, R_WT, front)
        u_target, _ = reachable_orientation_target(
            u_target, self.robot.feet_forward_W(ctx), self.config.orientation_max_yaw)
        self.orientation.set_targets(u_B, u_target)
        tasks = [self.posture, self.orientation]
        surfaces = {}
        wall = None  # the plane of the first wall a hand plans to land on
        if plan:
            for hand_plan in plan.hands.values():
                if not hand_plan.found:
                    continue
                s = Plane.from_point_normal(hand_plan.bip_W, self._surface_normal(hand_plan))
                if hand_plan.hand in ended:
                    # landed: the hand is on its surface, its chain in the post-impact
                    # stage; the QP could move it only by moving the legs and trunk
                    if self._is_wall(hand_plan):
                        wall = s if wall is None else wall
                    continue
                task = self.hand_tasks[hand_plan.hand]
                task.set_target(surface=s)
                task.set_target_point_W(hand_plan.bip_W)
                surfaces[hand_plan.hand] = s
                tasks.append(task)
                clearance = self._clearance_task(ctx, hand_plan, s)
                if clearance is not None:
                    tasks.append(clearance)
                if self.config.reach_weight > 0 and self._reaches_for(hand_plan, ctx, R_WT):
                    reach = self.reach_tasks[hand_plan.hand]
                    # it goes on after the hand's own impact; there the search's BIP
                    # follows the shoulder to the wall and the direction degenerates
                    # (docs/tasks.md, "Walls": measured, left as it is)
                    reach.inner.set_target_point_W(hand_plan.bip_W)
                    tasks.append(reach)
                if self._is_wall(hand_plan):
                    wall = s if wall is None else wall
                    if self.config.wall_approach_weight > 0:
                        approach = self.wall_approach_tasks[hand_plan.hand]
                        approach.inner.set_surfaces(s, s)
                        approach.inner.p2_B = np.asarray(hand_plan.bip_W, dtype=float)
                        tasks.append(approach)
            if len(surfaces) == 2:  # both hands still on their way
                self.distance.set_surfaces(surfaces["r_hand"], surfaces["l_hand"])
                tasks.append(self.distance)
            if wall is not None and self.config.head_clearance_weight > 0:
                # the head's stopping dampers against that wall (a fall heads for one)
                for damper in self.head_dampers:
                    damper.set_surface(wall)
                tasks += self.head_dampers
        if self.config.head_clearance_weight > 0:
            tasks += self.head_floor_dampers
        if landed and self.config.landed_brake_weight > 0 and (
                wall is not None or self.config.landed_brake_surfaces == "all"):
            tasks = [t for t in tasks if t is not self.orientation] + [self.landed_brake]
            if self.config.landed_brake_torso_kv > 0:
                tasks.append(self.landed_torso_brake)
        return tasks

    def _is_wall(self, hand_plan) -> bool:
        """Whether a hand's landing surface is a wall (far from horizontal: the hand's
        approach by its arm and the head's dampers apply, docs/tasks.md)."""
        n = self._surface_normal(hand_plan)
        return abs(n[2]) < self.config.wall_normal_z_max

    def _reaches_for(self, hand_plan, ctx, R_WT: np.ndarray) -> bool:
        """Whether the arms' reach task drives this hand (config.reach_surfaces); R_WT:
        the torso's orientation now."""
        which = self.config.reach_surfaces
        if which == "all":
            return True
        if which == "obstacles":
            return not self._is_floor(hand_plan)
        if self._is_wall(hand_plan):
            return True
        if which != "behind" or self._is_floor(hand_plan):
            return False
        # a raised surface behind the back: the BIP on the far side of the torso's
        # frontal plane through the hand's shoulder, where the arm has to swing back
        p_S = self.shoulders[hand_plan.hand].CalcPoseInWorld(ctx).translation()
        forward = R_WT.matrix()[:, 0]
        return float(forward @ (np.asarray(hand_plan.bip_W, dtype=float) - p_S)) < 0.0

    def _is_floor(self, hand_plan) -> bool:
        """Whether a hand's landing surface is the floor (or a surface at its height)."""
        surface = self.surfaces[hand_plan.surface_index]
        n = np.asarray(surface.normal_W, dtype=float)
        return float(n @ (surface.vertices_W[0] - np.array([0, 0, self.floor_height]))) \
            <= 0.01 and abs(n[2]) > 0.9

    def _clearance_task(self, ctx, hand_plan, s):
        """The hand's clearance task while it is not yet over its raised surface."""
        surface = self.surfaces[hand_plan.surface_index]
        n = np.asarray(surface.normal_W, dtype=float)
        if self._is_floor(hand_plan):
            return None  # the floor (or a surface at its height): nothing to clear
        p = self.robot.frame(hand_plan.hand).CalcPoseInWorld(ctx).translation()
        d = p - closest_point(surface, p)
        if np.linalg.norm(d - (d @ n) * n) < 0.02:
            return None  # over the surface: the relative-distance task brings it down
        task = self.clearance_tasks[hand_plan.hand]
        task.set_surfaces(s, s)
        task.p2_B = np.asarray(hand_plan.bip_W, dtype=float)  # a world point on the plane
        task.target = self.config.raised_surface_clearance
        return task

    def _surface_normal(self, hand_plan) -> np.ndarray:
        return np.asarray(self.surfaces[hand_plan.surface_index].normal_W, dtype=float)

    def touching_points(self, ctx, soles_touching: list[int]) -> list[ContactPoint]:
        """The sole corners of the touching soles that are on the floor now."""
        return touching_sole_points(self.robot, ctx, self.sole_points, soles_touching,
                                    self.floor_height, self.config.sole_corner_contact_height)

    def touching_landed_points(self, ctx, landed: list[int]) -> list[ContactPoint]:
        """The contact points of the landed impact bodies in `landed` (numbers of
        ``landed_points``), each body's with the normal of the face nearest its points'
        centroid (world up where none is within reach)."""
        points = []
        plant = self.robot.plant
        for k in landed:
            mine = self.landed_points.get(k, [])
            if not mine:
                continue
            frame = plant.GetFrameByName(mine[0].body_name, self.robot.model_instance)
            points += on_touched_face(mine, frame.CalcPoseInWorld(ctx), self.contact_faces)
        return points

    def step(self, kinematics, d_f: np.ndarray, plan, soles_touching: list[int],
             query_object=None, released_motors=(), landed_touching=()):
        """(q_ref, v_ref) per motor for this tick, and the QP solution.

        released_motors: the motors of the chains in their post-impact stage (their
        references come from elsewhere): the QP drops their joint limits and the
        self-collision dampers they move (``PreImpactQp.solve``). landed_touching: the
        landed impact bodies (not soles) touching now; with config.landed_contacts their
        points are contacts too.

        The references make the stiff PD give the QP's torque tau* at the tick:
        v_ref = v + qdd T (the velocity one control period ahead) and
        q_ref = q + (tau* - Kd (v_ref - v)) / Kp, so the PD's command starts inside the
        QP's torque limits instead of saturating on a reference one period ahead."""
        robot = self.robot
        ctx = kinematics.context
        released_set = {int(m) for m in released_motors}
        landed_hands = [h for h, motors in self.hand_motors.items() if motors <= released_set]
        tasks = self.tasks_for(ctx, d_f, plan, landed=len(released_motors) > 0,
                               landed_hands=landed_hands)
        points = self.touching_points(ctx, soles_touching)
        if self.config.landed_contacts and len(landed_touching):
            points = points + self.touching_landed_points(ctx, list(landed_touching))
        pairs = self.pairs if query_object is not None else None
        released = robot.v_index[np.asarray(released_motors, dtype=int)]
        sol = self.qp.solve(ctx, points, tasks, pairs, query_object, released)
        q = robot.joint_positions(kinematics.x)
        v = robot.joint_velocities(kinematics.x)
        if not sol.success:
            return None, sol
        return torque_references(robot, q, v, sol, self.kp, self.kd, self.period), sol
