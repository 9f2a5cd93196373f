"""Every configuration schema of fall_diagram, and every default, in one place.

Config flows one way: YAML -> these dataclasses (``scenario.load_scenario``) -> the
builder (``diagram.MakeFallDiagram``) -> the systems and QPs, which take explicit values.
This module imports no other part of the package. One ``#`` comment per field says what it
is; docs/scenarios.md lists them all.
"""

# No `from __future__ import annotations`: Drake's YAML loader reads the field types.
import dataclasses as dc
from typing import Optional, Union

from pydrake.multibody.plant import MultibodyPlantConfig

METHODS = ("stiff", "oneshot", "zero", "adaptive")
# The choices of the QP configs' contact_tangents (qp_core.ContactSet).
CONTACT_TANGENTS = ("world", "body")


# --------------------------------------------------------------------------------------
# The QPs (docs/gain_qp.md, docs/tasks.md)
# --------------------------------------------------------------------------------------


@dc.dataclass
class QpSolverConfig:
    """Solver fields common to GainQpConfig and PreImpactQpConfig (flat in their YAML)."""

    # Add joint damping (d * v) from the model to C.
    include_joint_damping: bool = True
    # Warm-start the solver with the previous solution of the same program.
    warm_start: bool = True
    # Solver: "auto" (DAQP where available, drake >= 1.52, else Clarabel), "clarabel",
    # "osqp", "daqp", "scs", "gurobi", "mosek", or the (slow) NLP solvers "snopt",
    # "ipopt", "nlopt"; whichever is available and enabled (available_solvers()).
    # (Drake's Clp returned wrong optima on these QPs: not offered.)
    solver: str = "auto"
    # Solver option overrides {name: value}, passed to SolverOptions for the chosen solver
    # (write floats with a decimal point: ints and floats are different option types).
    solver_options: dict[str, Union[int, float, str]] = dc.field(
        default_factory=dict
    )
    # Use the built-in per-solver defaults (TUNED_DEFAULTS) before the overrides above.
    use_tuned_solver_defaults: bool = True
    # A "solved" answer whose worst constraint violation, relative to 1 + |value|, exceeds
    # this is reported as success=False, status "inaccurate"; None = no check.
    violation_tolerance: Optional[float] = 1e-4
    # Number of programs (contact configurations / structures) kept in the cache (LRU).
    max_cached_programs: int = 16


@dc.dataclass
class GainQpConfig(QpSolverConfig):
    """Every weight, bound and solver option of the gain QP (SI units)."""

    # A tick that the solver fails (after the fallbacks of the rows beyond the paper) is
    # solved once more with this solver, with its tuned defaults: e.g. "clarabel" (an
    # interior-point method) where DAQP's active set cycles to its iteration limit on a
    # badly conditioned tick (a heavy gain_rate_weight); null: off, the tick fails and the
    # last gains are held (beyond the paper; docs/reproduction.md, "The gain-rate weight").
    fallback_solver: Optional[str] = None

    # Number of generators of the linearized friction cone per contact point (Ng).
    num_generators: int = 4
    # The tangents of each contact point's cone (and of the one-sided contact rows'
    # frames): "body", from the contact body's x axis projected on the contact plane (the
    # pyramid turns with the body, so the QP does not depend on the robot's heading), or
    # "world", from the world axes (on the floor the pyramid's edges along world x and y:
    # the QP's friction depends on the heading, with a 90-degree period at Ng = 4; the
    # default up to 93473f8; docs/gain_qp.md).
    contact_tangents: str = "body"
    # Coulomb friction coefficient mu of the linearized cone.
    friction_coefficient: float = 0.7
    # Weight of the posture set-point task on the actuated joints (eq. 1, 14).
    posture_weight: float = 1.0
    # Stiffness kp of the posture task (1/s^2); high: joint limits are kept by this task.
    posture_kp: float = 100.0
    # Damping kv of the posture task (1/s); None means 2 sqrt(posture_kp).
    posture_kv: Optional[float] = None
    # Weight of the CoM set-point task (active only when solve() gets a com_target); the
    # fall suite's drops: 10 and 50 keep the CoM over the feet through the impact, the
    # earlier 1 and 10 let the robot tip (docs/reproduction.md, "stance").
    com_weight: float = 10.0
    # Stiffness of the CoM task (1/s^2).
    com_kp: float = 50.0
    # Damping of the CoM task (1/s); None means 2 sqrt(com_kp).
    com_kv: Optional[float] = None
    # w_lambda: regularisation of the friction-cone coefficients (1/N^2).
    lambda_weight: float = 1e-6
    # w_G: regularisation of the gains, w_G (||K||^2 + ||B||^2) (SI gains).
    gain_weight: float = 1e-6
    # w_r: weight of ||(K - K_prev) / K_max||^2 + ||(B - B_prev) / B_max||^2 (previous
    # successful tick; each gain over its upper bound, or over k_scale, b_scale when
    # unbounded); 0 = off. Where e and edot are small the torque says little about K and B:
    # the term then holds them (beyond the paper).
    gain_rate_weight: float = 0.0
    # w_rB: the same term's weight on B, (B - B_prev) / B_n; None = gain_rate_weight. B's
    # torque, B edot, changes sign with the joint's velocity, so at one weight B swings
    # between 0 and its bound as the joint turns where K stays (beyond the paper;
    # docs/reproduction.md, "The gain-rate weight over the families").
    damping_rate_weight: Optional[float] = None
    # The gain-rate term inside the absorption only: for this long after the first
    # impact of a body that selects a joint (s), its rate term weighs
    # gain_rate_window_weight on both gains instead of gain_rate_weight and
    # damping_rate_weight, which act after it (the gains hold through the absorption, and
    # may stiffen at once when the body slides on after it; beyond the paper;
    # docs/reproduction.md, "The gain-rate term inside the absorption"). None: off. Both
    # or neither.
    gain_rate_window: Optional[float] = None
    gain_rate_window_weight: Optional[float] = None
    # With gain_rate_window: the window opens only at a feet-first landing, at the
    # impacts of the soles that touch before any other impact body (a hand, a knee), for
    # the motors those soles select; a fall that lands on the hands or knees keeps
    # gain_rate_weight throughout, and so do the chains of later impacts. A feet-first
    # landing is the one that must end standing, and the legs carry it (beyond the paper;
    # docs/reproduction.md, "The gain-rate window of a feet-first landing"). False: every
    # impact opens it.
    gain_rate_window_feet_first: bool = False
    # w_t: weight of ||(K - K_prev - dK_prev) / K_n||^2 + ||(B - B_prev - dB_prev) / B_n||^2,
    # dK_prev = the previous tick's change K_prev - K_prev2 (each centre clipped to the
    # gain's box): the squared second difference of the gain profile, its discrete
    # curvature. It leaves a ramp free (a gain may keep rising or falling at its rate) and
    # charges a turn: what it penalises is the direction reversal itself, not the change
    # (beyond the paper; docs/reproduction.md, "A curvature term on the gains"); 0 = off.
    gain_trend_weight: float = 0.0
    # w_tB: the curvature term's weight on B; None = gain_trend_weight.
    damping_trend_weight: Optional[float] = None
    # The curvature term acts on a selected joint only for this long after the first
    # impact of a body that selects it (s; the absorption), and not after: the gains then
    # move as the gain-rate term alone lets them (a body that slides on after the
    # landing). None: for the whole time in S.
    gain_trend_window: Optional[float] = None
    # w_c: weight of sum_i |K_i - K_prev,i| / K_n,i + |B_i - B_prev,i| / B_n,i, an L1 gain
    # change with the same previous gains and norms (a slack per gain, 4 rows per selected
    # joint); 0 = off. Unlike the quadratic term it leaves a gain exactly where it was
    # unless moving it is worth more than w_c per unit of its range (beyond the paper; an
    # ablation, off by default: DAQP needs about 4 x the iterations, docs/reproduction.md,
    # "Gain reversals in the pushes").
    gain_change_weight: float = 0.0
    # w_f: weight of sum_i (max(0, K_prev,i - K_i) / K_n,i)^2 + (the same for B), the
    # squares of the gains' falls alone, through the same slacks (a gain may stiffen at
    # once and softens at a cost; beyond the paper; an ablation, off by default:
    # docs/reproduction.md, "A weight on B, heavier weights, and the whole suite at 3e7").
    # Not together with gain_change_weight.
    gain_fall_weight: float = 0.0
    # w_j: weight of ||((K - K_prev) e + (B - B_prev) edot) / tau_max||^2 on the selected
    # joints, the jump of each commanded PD torque at a tick against what the held gains
    # give at the tick's errors (previous successful tick): the gains' change charged
    # only in the direction that changes the torque now (beyond the paper; an ablation,
    # off by default: docs/reproduction.md, "A weight on the torque's jump"); 0 = off.
    torque_jump_weight: float = 0.0
    # Rows that keep the PD torque within the limits at the end of the hold too: with the
    # errors predicted one hold ahead, e + edot T and edot - qdd_prev T (qdd_prev: the
    # previous tick's accelerations), K e_T + B edot_T inside the torque box (beyond the
    # paper: the gains are held between ticks while e and edot move).
    hold_torque_rows: bool = False
    # With hold_torque_rows: the joint accelerations over the hold are uncertain by
    # +- hold_acceleration_gain x the ones measured over the previous hold (|dv| / dt
    # between the last two ticks, per joint): two rows per joint keep the torque within
    # the limits at both ends of that interval (robust to the impact's deceleration, which
    # the previous tick's model accelerations miss); None: the predicted row only.
    hold_acceleration_gain: Optional[float] = None
    # vbar of eq. (11): bound on the contact-point velocity after one control period (m/s);
    # keep it below g * controller.control_period (0.049 m/s at 5 ms) or the QP may let the
    # robot fall through
    # the floor for a tick (and then choose too-low gains).
    contact_velocity_bound: float = 0.01
    # Rows of eq. (11): "body" = the 6D spatial velocity (world) of each contact body at the
    # centroid of its contact points (the paper's S_M J, non-redundant); "3d" = the world
    # velocity of every contact point (12 rows, rank 6, for 4 points on one foot);
    # "normal" = only the normal component of every contact point.
    contact_velocity_mode: str = "body"
    # One-sided eq. (11) for compliant contacts: only the velocity *into* the surface must
    # fall to vbar within Delta T; along the surface and away from it, the next velocity may
    # stay at its current value when that exceeds vbar (a pad that rebounds, a sole that
    # rolls). False: the paper's two-sided bound, infeasible when a pad rebounds faster
    # than the torque limits can pull it back.
    contact_velocity_one_sided: bool = True
    # Weight of a slack on every row of eq. (11) (per (m/s^2)^2 or (rad/s^2)^2); None = hard
    # rows, the paper's form. A hard (11) is infeasible at ticks where the contact cannot
    # be stopped within Delta T by torques of the right sign (K, B >= 0); the slack keeps
    # the QP feasible and makes it approach the bound as closely as it can instead.
    contact_velocity_slack_weight: Optional[float] = 1.0e4
    # Angular counterpart of contact_velocity_bound in "body" mode (rad/s).
    contact_angular_velocity_bound: float = 0.1
    # Box on every generalized acceleration, eq. (13) (rad/s^2 or m/s^2); None = no box.
    qdd_bound: Optional[float] = 1000.0
    # Upper bound on every K (Nm/rad); None = unbounded (the authors' later code: 2000).
    k_max: Optional[float] = None
    # Upper bound on every B (Nm s/rad); None = unbounded (the authors' later code: 2000).
    b_max: Optional[float] = None
    # Engagement floor on the selected joints, K / K_max >= engagement_floor (mode
    # "stiffness"; mode "either": K / K_max + B / B_max, the gains over their bounds, or
    # over k_scale, b_scale when unbounded), so that a joint whose chain has touched is
    # never servo-off (K = B = 0; beyond the paper). With "stiffness" B stays free to fall
    # to 0 when the joint turns (paper Fig. 5), and at the impact, where e ~ 0, the floor
    # costs no torque: it is a least stiffness towards the pre-impact posture.
    # Lowered per joint and tick so that each gain alone at the floor keeps its torque
    # within 0.9 x the limit (at the tick, and at the hold's ends with hold_torque_rows).
    # A tick whose QP fails with the floor is solved again without it, and then without
    # the hold rows too (the solution says so, `floor_dropped`, `hold_rows_dropped`):
    # these rows never fail a tick. None = off.
    engagement_floor: Optional[float] = None
    engagement_mode: str = "stiffness"
    # The torques of the non-selected joints that solve() is given a PD model for (its
    # pd_model argument: the joints' gains, on their references) stay within +-
    # pd_model_band x their effort limit of that PD's torque at the tick (clipped to the
    # limit), instead of anywhere in their effort box: the QP's prediction of how the body
    # moves then has the torques those motors will give (beyond the paper, whose
    # non-selected torques are free). A tick infeasible with the band solves again without
    # it (the solution says so, `pd_model_dropped`).
    pd_model_band: float = 0.1
    # Over-damping ratio c: B >= c K (s); None = off (the authors' later code: 0.1).
    overdamping_ratio: Optional[float] = None
    # B / B_n = K / K_n on every selected joint (each gain over its upper bound, or over
    # k_scale, b_scale when unbounded): one compliance scale per joint, K = s K_max and
    # B = s B_max, s in [0, 1], so that the joint's one torque equation determines it
    # (beyond the paper, whose K and B the torque does not separate; an ablation:
    # docs/reproduction.md, "A curvature term on the gains"). Not with overdamping_ratio.
    damping_tie: bool = False
    # Decision-variable scaling: k = K / k_scale (Nm/rad per unit).
    k_scale: float = 100.0
    # Decision-variable scaling: b = B / b_scale (Nm s/rad per unit).
    b_scale: float = 10.0
    # Tiny Tikhonov term on every scaled decision variable (keeps the Hessian definite).
    regularization: float = 1e-8
    # "full" (the paper's X = (qdd, lambda, K, B), default) or "reduced" (qdd eliminated).
    formulation: str = "full"


@dc.dataclass
class PreImpactQpConfig(QpSolverConfig):
    """Every weight, bound and option of the pre-impact QP (SI units)."""

    # "eliminated" (x = (qdd, lambda), tau substituted), "tau" (x = (qdd, tau, lambda)) or
    # "auto": "eliminated" with DAQP, "tau" with any other solver (the faster of the two
    # for each, docs/tasks.md).
    formulation: str = "auto"
    # Number of generators of the linearized friction cone per contact point (Ng).
    num_generators: int = 4
    # The tangents of each contact point's cone (and of the one-sided contact rows'
    # frames): "body", from the contact body's x axis projected on the contact plane (the
    # pyramid turns with the body, so the QP does not depend on the robot's heading), or
    # "world", from the world axes (on the floor the pyramid's edges along world x and y:
    # the QP's friction depends on the heading, with a 90-degree period at Ng = 4; the
    # default up to 93473f8; docs/gain_qp.md).
    contact_tangents: str = "body"
    # Coulomb friction coefficient mu of the linearized cone.
    friction_coefficient: float = 0.7
    # Contact rows: "acceleration" = the contact points do not accelerate,
    # P (J_c qdd + Jdot_c v) = -contact_velocity_gain P J_c v (equality); "velocity" = the
    # gain QP's eq. (11): |P (J_c v + dT (J_c qdd + Jdot_c v))| <= contact_velocity_bound.
    # P: an orthonormal basis of the rigid-motion subspace of each body's points (6 rows
    # for >= 3 non-collinear points, 5 for a line (an edge: free to roll about it), 3 for
    # a single point), so redundant points never make redundant rows.
    contact_mode: str = "acceleration"
    # k_c (1/s) of the acceleration mode: damps a residual contact-point velocity.
    contact_velocity_gain: float = 0.0
    # vbar of the velocity mode (m/s).
    contact_velocity_bound: float = 0.01
    # w_tau: regularisation of the actuator torques (1/(N m)^2).
    torque_weight: float = 1e-5
    # w_lambda: regularisation of the friction-cone coefficients (1/N^2).
    lambda_weight: float = 1e-6
    # w_qdd: regularisation of the generalized accelerations (keeps the Hessian definite).
    qdd_weight: float = 1e-6
    # Box on every generalized acceleration (rad/s^2 or m/s^2); None = no box.
    qdd_bound: Optional[float] = 1000.0
    # The torque box is torque_limit_scale * the actuators' effort limits.
    torque_limit_scale: float = 1.0
    # Joint position limits as acceleration bounds (every single-dof joint with limits).
    joint_limits: bool = True
    # "horizon": q_min + m <= q + v h + qdd h^2 / 2 <= q_max - m (h = joint_limit_horizon,
    # m = joint_limit_margin); "damper": the velocity damper of the next velocity,
    # v + qdd dT >= -xi (d - d_s) / (d_i - d_s) when d = q - q_min < d_i (and mirrored).
    joint_limit_mode: str = "horizon"
    # h of the horizon mode (s).
    joint_limit_horizon: float = 0.1
    # Margin m inside the joint limits (rad), both modes (added to d_s in damper mode).
    joint_limit_margin: float = 0.0
    # d_i of the damper mode (rad): the damper acts closer than this to a limit.
    joint_damper_interaction_distance: float = 0.1
    # d_s of the damper mode (rad): the damper stops the joint at this distance.
    joint_damper_safety_distance: float = 0.01
    # xi of the damper mode (rad/s): allowed approach speed at d = d_i.
    joint_damper_gain: float = 0.5
    # Joint velocity limits as acceleration bounds: |v + qdd h_v| <= scale * v_max.
    velocity_limits: bool = True
    # h_v (s); None = the control period.
    velocity_limit_horizon: Optional[float] = None
    # scale applied to the model's velocity limits.
    velocity_limit_scale: float = 1.0
    # Self-collision dampers (pairs given to solve()): d_i (m), active below it.
    self_collision_interaction_distance: float = 0.05
    # d_s (m): the damper stops the approach at this distance.
    self_collision_safety_distance: float = 0.01
    # xi (m/s): ddot + dT d_ddot >= -xi (d - d_s) / (d_i - d_s); None = automatic: set
    # on entry into the interaction zone to the approach speed (d_i - d_s)/(d - d_s) + the
    # offset below, so that the damper is feasible when it switches on (Tasks' CollisionConstr).
    self_collision_damping: Optional[float] = None
    # xi offset of the automatic damping (m/s).
    self_collision_damping_offset: float = 0.1
    # When the QP fails (infeasible, inaccurate), solve it once more without the joint
    # position / velocity limit bounds and the self-collision dampers (the acceleration
    # box, torque limits, dynamics and contacts kept); such a solution has
    # limits_relaxed = True and status "<status>_limits_relaxed". False: the paper's hard
    # constraints, the tick fails.
    relax_limits_on_failure: bool = True


# --------------------------------------------------------------------------------------
# The pre-impact stage and the scenario
# --------------------------------------------------------------------------------------


@dc.dataclass
class ReshapingConfig:
    # Run the pre-impact stage after a detected fall (all methods: it precedes the gains).
    enabled: bool = True
    # A corner of a touching sole is one of the pre-impact QP's contacts while it is closer
    # to the floor than this (m; its pad's bottom, negative when the pad is compressed). At
    # 0.002 an unloaded heel still counts while the foot starts tipping over its toes, and
    # the QP plans heel forces that the compliant pads cannot give (docs/reproduction.md,
    # "Where the pushes' stop arrivals come from").
    sole_corner_contact_height: float = 0.002
    # From the landing (the first impact of a body other than a sole) on, the pre-impact
    # QP also takes the contact points of every landed impact body that touches (hands,
    # knees) as contacts, each with the normal of the face it is on, so that its plan for
    # the motors still following it (the legs; the trunk for the methods that do not
    # select it) has the body carried by the hands as it is, not by the soles alone
    # (beyond the paper; an option, off by default: docs/reproduction.md, "Landed
    # contacts in the pre-impact QP").
    landed_contacts: bool = False
    # Fall type: None = the nearer of front and back (paper IV-C.1, Fig. 3); True = front;
    # False = back.
    front: Optional[bool] = None
    # Vector orientation task (eqs. 3-5): torso lateral axis _|_ fall direction.
    orientation_weight: float = 100.0
    orientation_kp: float = 100.0
    # The orientation target's heading at most this far (rad) from the feet's (beyond the
    # paper, whose falls are front or back): a sideways fall asks for a 90-degree turn,
    # beyond HRP-4's yaw joints over planted feet (HIP_Y 0.785 + CHEST_Y 0.611 rad), and
    # drives them into their limits. null (default): the paper's target. 1.0 helps the
    # sideways push but not the suite (docs/tasks.md: tasks.reachable_orientation_target).
    orientation_max_yaw: Optional[float] = None
    # Hands' positions in their surfaces' frames, x and y (IV-C.3), towards the BIPs.
    hand_position_weight: float = 30.0
    hand_position_kp: float = 100.0
    # Relative distance of the two hands to their surfaces (eqs. 6-9): equal, so that they
    # touch together.
    relative_distance_weight: float = 5.0
    relative_distance_kp: float = 40.0
    # A hand heading for a raised surface (table, box, step) first keeps this height (m)
    # above the surface's plane until it is over the surface, so that it lands on the top
    # rather than against the near edge (beyond the paper).
    raised_surface_clearance: float = 0.12
    clearance_weight: float = 300.0
    clearance_kp: float = 400.0
    # A hand heading for a wall (a landing surface whose unit normal has |n_z| below
    # wall_normal_z_max) is also driven along the wall's normal onto its plane by its arm's
    # joints alone, so that it touches before the head (beyond the paper: on a vertical
    # surface the body part farthest along the fall touches first, while on a floor every
    # part meets the plane when the body is level, so the fall itself brings the hands
    # there). Arm joints only: the whole-body version leans the torso, and the head with
    # it, towards the wall. weight 0: off (docs/tasks.md).
    wall_approach_weight: float = 30.0
    wall_approach_kp: float = 100.0
    # A hand's arm is also pointed at its BIP: the unit vector from its shoulder to the
    # hand towards the one from the shoulder to the BIP (tasks.ReachDirectionTask), by
    # the arm's joints alone. From a hanging arm the hand's position task asks for a
    # vertical acceleration that the arm gives only with large joint accelerations, so
    # the hands stay low and touch a wall at the waist (beyond the paper; docs/tasks.md,
    # "Walls"). reach_surfaces: "walls" (hands heading for a wall), "behind" (a wall, or
    # a raised surface whose BIP is behind the torso's frontal plane through the hand's
    # shoulder: a backward fall onto a table, where the hanging arm has to swing back
    # past the pelvis), "obstacles" (any surface but the floor) or "all" (every landing
    # surface). weight 0: off.
    reach_weight: float = 100.0
    reach_kp: float = 100.0
    reach_surfaces: str = "behind"
    wall_normal_z_max: float = 0.5
    # A hand's landing tasks (its position, clearance, reach and wall approach, and the
    # hands' relative distance) end once its chain is in its post-impact stage: the hand
    # is on its surface and its arm follows the gain QP or its frozen posture, so the QP
    # could move it only through the legs and trunk (beyond the paper; docs/tasks.md,
    # "Walls"). false: they go on, their BIP following the shoulder.
    end_hand_tasks_at_landing: bool = False
    # After the landing on a wall (a chain in its post-impact stage while a hand's plan is
    # a wall; landed_brake_surfaces "all": any landing), the joints still following the
    # stage (the legs, and the trunk for the methods that do not select it) brake: a task
    # qdd* = -landed_brake_kv v on every motor (weight landed_brake_weight), and the torso
    # orientation task ends, its fall being over. Without it the stage goes on turning the
    # torso and bending the knees of a body that leans on the wall, which slides down or
    # along it (beyond the paper; docs/tasks.md, "Walls"). weight 0: off.
    landed_brake_weight: float = 30.0
    landed_brake_kv: float = 20.0
    # With the landed brake, the torso's lateral axis brakes too (u_dot* = -kv u_dot, its
    # yaw and roll rate; the same weight); 0: off, an option (on walls at 20 it keeps more
    # robots up against the wall but not fewer head contacts, and stiff's grow;
    # docs/tasks.md, "Walls").
    landed_brake_torso_kv: float = 0.0
    landed_brake_surfaces: str = "walls"
    # The head's collision spheres decelerate so as to stop head_clearance_safety_distance
    # (m) before such a wall's plane once they are within head_clearance_interaction_
    # distance of it and approach it (a soft stopping damper, tasks.
    # PlaneClearanceDamperTask: the chest, hips and neck flex the head away; the back
    # then meets the wall instead). weight 0: off.
    head_clearance_weight: float = 300.0
    head_clearance_interaction_distance: float = 0.4
    head_clearance_safety_distance: float = 0.05
    # The same dampers against the floor's plane, in every fall (not only at walls).
    head_clearance_floor: bool = True
    # Posture task: bend the knees (lower the CoM, avoid the singular straight-leg falls of
    # the paper's ref. [1]); other joints towards their initial posture.
    posture_weight: float = 1.0
    posture_kp: float = 20.0
    # Knee flexion target (rad) during the fall; hips and ankles take half of it each.
    knee_bend: float = 0.9
    # Period (s) of the landing-point search (IV-B); its plan is held in between. null: at
    # every evaluation of its output (the pre-impact tick and the log: twice a tick). The
    # search costs about 2 ms a call; a BIP moves by a median of 4-11 mm in 20 ms of a
    # fall (docs/method.md).
    landing_search_period: Optional[float] = 0.02
    # The time-reachable BIP (beyond the paper; docs/landing.md): each hand's BIP moves to
    # the nearest point of its surface that the arm reaches when its direction (shoulder to
    # hand) turns at this speed (rad/s) from the one it had at the detection, until the
    # hand's contact predicted by the falling stick (the CoM's inverted pendulum). The
    # paper's BIP stays wherever the arm reaches it in time. HRP-4's shoulder pitch
    # velocity limit is 2.96 rad/s. null: off (the paper's BIP). Needs a
    # landing_search_period.
    bip_reach_speed: Optional[float] = None
    # true: the plan stops changing at the landing (the first contact of a body other
    # than a sole, seen at a search; needs a landing_search_period), and the hands that
    # have not touched keep the BIPs of that moment. Measured worse over the suite (more
    # head contacts: docs/method.md), so off: the search runs to the end of the run.
    landing_plan_fixed_at_landing: bool = False
    # Self-collision avoidance: velocity dampers on the signed distances of these robot
    # collision-geometry pairs (names as in the model, "<link>_<tag>"), from SceneGraph.
    self_collision_pairs: list[list[str]] = dc.field(default_factory=lambda: [
        ["r_wrist_hand", "torso_torso"], ["l_wrist_hand", "torso_torso"],
        ["r_wrist_hand", "body_pelvis"], ["l_wrist_hand", "body_pelvis"],
        ["r_wrist_hand", "l_wrist_hand"],
        ["R_ELBOW_P_LINK_elbow", "torso_torso"], ["L_ELBOW_P_LINK_elbow", "torso_torso"],
        ["R_KNEE_P_LINK_knee", "L_KNEE_P_LINK_knee"],
    ])
    # The pre-impact whole-body QP (docs/tasks.md); it runs at controller.control_period.
    # Its joints stay 0.1 rad inside their limits (joint_limit_margin), so that the body
    # lands with range left for the hands' impact to move them (at 0, the pushes landed
    # with CHEST_P 0.05-0.1 rad from a stop and reached it in the first milliseconds;
    # docs/reproduction.md, "Where the pushes' stop arrivals come from").
    qp: PreImpactQpConfig = dc.field(
        default_factory=lambda: PreImpactQpConfig(joint_limit_margin=0.1))


def _default_plant_config() -> MultibodyPlantConfig:
    # Discrete plant at 1 ms, point contact, Drake's SAP solver with its "lagged" convex
    # approximation: Hunt-Crossley dissipation, so an impact force grows from zero instead of
    # jumping (docs/method.md). The stiff explicit PD is stable at this step thanks to the
    # drives' reflected inertia.
    return MultibodyPlantConfig(
        time_step=0.001,
        contact_model="point",
        discrete_contact_approximation="lagged",
        penetration_allowance=0.001,
        stiction_tolerance=0.0001,
    )


@dc.dataclass
class ModelConfig:
    # Robot description: a package:// URL, or a path relative to the scenario file.
    file: str = "package://fall_diagram_models/hrp4/hrp4.urdf"
    # Extra package.xml files (paths relative to the scenario file) for package:// URLs.
    package_xmls: list[str] = dc.field(default_factory=list)
    # HRP-4 joint / link name (as in the reference description) -> name in `file`, for a
    # model whose names differ. Names not listed are used as they are.
    name_map: dict[str, str] = dc.field(default_factory=dict)
    # Contact pads: when set, replace the point-contact stiffness (N/m) and the Hunt-Crossley
    # dissipation (s/m) of every robot collision geometry (the model file's own values
    # otherwise: 3e5 N/m and 1.8 s/m for models/hrp4, docs/model.md).
    pad_stiffness: float | None = None
    pad_dissipation: float | None = None
    # Hydroelastic modulus (Pa) of the soles', knees' and hands' spheres under
    # plant.contact_model "hydroelastic_with_fallback". A compliant sphere pressed a depth d
    # into a rigid plane carries F = pi E d^2 whatever its radius: 6e8 Pa gives the point
    # model's standing compression (0.16 mm per sole corner, docs/impact_physics.md).
    hydroelastic_modulus: float = 6.0e8


@dc.dataclass
class InitialConfig:
    # Height (m) of the lowest sole point above the floor at release.
    drop_height: float = 1.0
    # Base (waist) orientation at release, roll-pitch-yaw (rad).
    base_rpy: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Base horizontal position (m).
    base_xy: list[float] = dc.field(default_factory=lambda: [0.0, 0.0])
    # Joint positions (rad) by HRP-4 joint name; joints not listed start at 0.
    joint_positions: dict[str, float] = dc.field(default_factory=dict)
    # Base linear velocity in world (m/s) at release.
    base_velocity: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])


@dc.dataclass
class BoxConfig:
    # Name (unique): geometry "env/<name>", landing surfaces "<name>/<face>".
    name: str = "box"
    # Centre (m) and orientation (roll pitch yaw, rad) in the world.
    center: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.5])
    rpy: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Size along the box's x, y, z (m).
    size: list[float] = dc.field(default_factory=lambda: [1.0, 1.0, 1.0])
    # Coulomb friction.
    friction: float = 0.8
    # Faces offered to the landing-point search as candidate impact surfaces: any of top,
    # front (+x), back (-x), left (+y), right (-y), bottom.
    landing_faces: list[str] = dc.field(default_factory=lambda: ["top"])
    # Display colour (RGBA).
    color: list[float] = dc.field(default_factory=lambda: [0.55, 0.45, 0.35, 1.0])


@dc.dataclass
class EnvironmentConfig:
    # Height (m) of the floor plane.
    floor_height: float = 0.0
    # Coulomb friction of the floor (static = dynamic).
    floor_friction: float = 0.8
    # Point-contact stiffness of the floor (N/m): much stiffer than the robot's pads, whose
    # compliance (models/hrp4, docs/model.md) then sets the contact's.
    floor_stiffness: float = 1.0e7
    # Hunt-Crossley dissipation of the floor and boxes (s/m), used by the "lagged" and
    # "similar" contact approximations (the default). Drake combines a pair's values as a
    # mean weighted by the other geometry's stiffness, d = (k_f d_p + k_p d_f) / (k_p + k_f):
    # equal to the pads' (1.8 s/m, models/hrp4), the pair's is the pads' whatever the
    # stiffnesses. Before it was set, Drake's default (from the plant's penetration
    # allowance, about 50 s/m) entered every pair (docs/impact_physics.md).
    floor_dissipation: float = 1.8
    # SAP dissipation time scale of the floor (s), used by approximation "sap"; added to
    # the pads' own.
    floor_relaxation_time: float = 0.0
    # Half-size (m) of the floor rectangle offered to the landing search.
    floor_half_size: float = 10.0
    # Tables, walls, boxes, steps: welded boxes, collision geometry and landing surfaces.
    boxes: list[BoxConfig] = dc.field(default_factory=list)


@dc.dataclass
class PushConfig:
    # HRP-4 link pushed.
    body: str = "torso"
    # Force (N) in the world frame, applied at `point` ...
    force: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    # ... a point of the body, in the body frame (m).
    point: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Start time and duration (s).
    start: float = 0.1
    duration: float = 0.1


@dc.dataclass
class FallDetectionConfig:
    # Run the fall detector (IV step 1). Off: never detects (the drop test needs none).
    enabled: bool = True
    # A fall when the capture point leaves the support polygon (feet in contact) by more
    # than this (m) ...
    capture_point_margin: float = 0.02
    # ... or the torso tilts more than this from vertical (rad) ...
    tilt_threshold: float = 0.35
    # ... or the waist's angular speed exceeds this (rad/s).
    angular_velocity_threshold: float = 2.0
    # Minimum horizontal CoM displacement (m) for eq. (2)'s direction; before that, the
    # direction of the capture point from the support polygon's centre.
    direction_min_displacement: float = 0.005


@dc.dataclass
class GainTable:
    # Per-joint overrides (Nm/rad); joints not listed use the HRP-class defaults of
    # fall_diagram.robot.DEFAULT_GAINS (JVRC-1 figures, see docs/model.md).
    kp: dict[str, float] = dc.field(default_factory=dict)
    # Per-joint overrides (Nm s/rad).
    kd: dict[str, float] = dc.field(default_factory=dict)


@dc.dataclass
class OneshotConfig:
    # Predefined static low gains switched on at impact (the paper's ref. [1]; its values
    # are not published), as a fraction of the stiff gains (docs/reproduction.md has the
    # sweep: at 1 % and above the legs of this model hold the 1 m drop) ...
    kp_scale: float = 0.002
    kd_scale: float = 0.02
    # ... or per-joint absolute values (Nm/rad, Nm s/rad), which take precedence.
    kp: dict[str, float] = dc.field(default_factory=dict)
    kd: dict[str, float] = dc.field(default_factory=dict)
    # "chains": only the motors of the chains whose bodies touched (like the adaptive QP's
    # selected joints); "all": every motor switches at the first impact.
    scope: str = "chains"


@dc.dataclass
class ZeroConfig:
    # Servo-off at impact: "all" motors at the first impact, or only the impacted "chains".
    scope: str = "all"


@dc.dataclass
class StanceConfig:
    # After a feet-first landing (only soles have touched, and nothing of the trunk), once
    # the impact is absorbed, a balance controller takes the whole body: a whole-body QP
    # (the pre-impact QP's formulation) with the CoM over the support, the torso upright
    # and a light posture task, realised by the stiff PD as in the pre-impact stage. The
    # paper leaves what follows the absorption open (docs/method.md, "Phases").
    enabled: bool = True
    # "balance": the balance QP below; "stiffen": the stiff PD from the posture at the
    # stance's start back to the posture frozen at the impact, along a smooth (minimum
    # jerk) path of `return_time`, without a QP.
    mode: str = "balance"
    # Duration of the "stiffen" return (s).
    return_time: float = 1.0
    # The stance starts this long after the first impact (s): the gain QP has the impact's
    # transient (the 10 ms in which the IMU and contact-force peaks happen), the balance QP
    # the rest of the absorption and the stance. The fall suite's drops measured 20 ms
    # against waiting for the CoM to stop descending (docs/reproduction.md, "stance").
    absorb_time: float = 0.02
    # ... and, when set, not before the CoM has stopped descending: its vertical velocity
    # above this (m/s) for `absorbed_hold` (s). null: the time alone.
    absorbed_com_velocity: Optional[float] = None
    absorbed_hold: float = 0.03
    # Horizontal CoM: a capture-point law (tasks.CapturePointTask) that drives the capture
    # point to the centre of both soles at the rate capture_point_gain * omega (omega =
    # sqrt(g / CoM height), about 3.5 /s), with its ZMP kept zmp_margin (m) inside the
    # loaded soles' polygon. Vertical CoM: held at its height when the stance starts
    # (stiffness com_height_kp, 1/s^2, damping 2 sqrt(kp)). One weight for both.
    capture_point_gain: float = 1.0
    zmp_margin: float = 0.015
    com_height_kp: float = 30.0
    com_weight: float = 10.0
    # Torso upright (vector orientation task on the torso's z axis).
    torso_kp: float = 50.0
    torso_weight: float = 10.0
    # The same task's stiffness on the torso's forward or backward lean alone (the error
    # along its heading; critically damped), torso_kp on its sideways lean; null: torso_kp
    # for both (docs/reproduction.md, "Stance ablations").
    torso_pitch_kp: Optional[float] = None
    # Posture task towards the posture frozen at the impact (q_init for joints that did
    # not impact).
    posture_kp: float = 10.0
    posture_weight: float = 0.1
    # A sole in the air (a landing on one foot, or a foot that lifted) comes down flat
    # onto the floor. Its bandwidth (sqrt(400) = 20 rad/s) is well above the pendulum's
    # omega = sqrt(g / h) (about 3.5 rad/s), and its weight above the CoM's: the capture
    # point is driven to the centre of both soles, outside a one-foot support, so the foot
    # must be down before the CoM diverges (at 100 / s^2 and weight 10 a foot could hover
    # 10-15 mm above the floor for a second while the robot fell towards it).
    foot_kp: float = 400.0
    foot_weight: float = 100.0
    # ... and a sole that was loaded during the stance and lifts is also held where it
    # last stood, horizontally (x, y of its centre; the same weight and stiffness):
    # otherwise nothing places a lifted foot, which drifts sideways with the leg.
    foot_hold_xy: bool = True
    # With no sole loaded (a landing that bounced), the QP without contacts brings the
    # posture back to the one frozen at the impact, the torso up and both soles flat.
    airborne_posture_kp: float = 100.0
    airborne_posture_weight: float = 1.0
    # The lean (beyond the paper; an option, off: docs/tasks.md "Walls" has its ablation,
    # docs/method.md "Phases" its rules): after a landing whose hands are on a wall
    # (lean_surfaces "walls": a face with |n_z| below reshaping.wall_normal_z_max;
    # "obstacles": any face but the floor) while a sole still carries the robot, no impact
    # body but soles and hands has touched and the head touches nothing, the same
    # controller takes the whole body lean_absorb_time (s) after the first hand's impact:
    # the loaded soles' corners and the loaded hands' spheres on the face (with its
    # normal) as contacts, the CoM held where the lean started (all three axes, stiffness
    # lean_com_kp 1/s^2, critically damped, com_weight), the torso's z and x axes held
    # (lean_torso_kp, torso_weight), the posture held (posture_kp, posture_weight), the
    # head's dampers against the face, the joint-limit damper, and a sole in the air down
    # flat onto the floor (the foot tasks above). Without a hand on the face it balances
    # on the soles as after a feet-first landing. The trunk and the arms' links may rest
    # on the obstacle; the head touching anything, a knee's impact, or the CoM more than
    # lean_max_descent (m) below where the lean started (the body going down) ends it,
    # and the method's post-impact stage has the robot again.
    lean: bool = False
    lean_surfaces: str = "walls"
    lean_absorb_time: float = 0.03
    lean_max_descent: float = 0.15
    # The arm of a hand that has not touched yet (or touched less than lean_absorb_time
    # ago) stays with the method (its pre-impact references, then its own impact's
    # compliance) and joins the lean lean_absorb_time after its impact; false: the lean
    # takes every motor at its start.
    lean_wait_for_hands: bool = True
    # Only a face in front of the torso (its normal against the torso's forward axis at
    # the start): leaning back against a wall, the hands behind the back, a lean held in
    # 7 of 17 and 7 of 24 falls, against 13 of 13 and 12 of 16 facing it (docs/tasks.md,
    # "Walls").
    lean_front_only: bool = True
    # A hand's contact spheres within this gap (m) of the face are its contacts.
    lean_contact_gap: float = 0.01
    lean_com_kp: float = 30.0
    # ... and trails the CoM by at most lean_com_reach (m) per axis: a body pushed off
    # the target (sliding down the wall) is braked where it is, not lifted back.
    lean_com_reach: float = 0.05
    lean_torso_kp: float = 50.0
    # ... and the head's stopping dampers against that face (the pre-impact stage's,
    # docs/tasks.md "Walls"; weight 0: none).
    lean_head_clearance_weight: float = 300.0
    lean_head_interaction_distance: float = 0.4
    lean_head_safety_distance: float = 0.05
    # ... and the joint-limit damper (tasks.JointLimitDamperTask, its default distances)
    # on every joint (weight 0: none).
    lean_joint_limit_weight: float = 1000.0
    # The stance QP (the pre-impact QP's options; it runs at controller.control_period).
    qp: PreImpactQpConfig = dc.field(default_factory=PreImpactQpConfig)


@dc.dataclass
class RecoveryConfig:
    # After the impact is absorbed, a chain's motors leave the gain QP and return to the
    # stiff gains holding the posture they have reached (beyond the paper, which leaves
    # what follows the absorption open; docs/method.md, "Recovery after the absorption").
    # The PD torque is blended, tau = (1 - s) tau_QP + s tau_stiff, s a smoothstep over
    # ramp_time: tau_QP the last QP gains on the frozen pre-impact posture, tau_stiff the
    # stiff gains on the posture at the recovery's start. false: the gain QP keeps the
    # chain until the end (the paper).
    enabled: bool = True
    # A chain recovers once every touched impact body whose chain holds the motor has
    # touched at least this long ago (s) ...
    after: float = 0.1
    # ... every motor of those chains moves slower than this (rad/s) ...
    speed: float = 0.5
    # ... and the robot's CoM slower than this (m/s): the body has stopped on its
    # supports (a still arm under a trunk still rotating onto a table has not absorbed
    # the fall); null: no CoM condition.
    com_speed: Optional[float] = 0.2
    # The blend's duration (s).
    ramp_time: float = 0.2
    # The impact bodies (robot.impact_bodies names) whose chains recover; empty: all.
    bodies: list[str] = dc.field(default_factory=list)


@dc.dataclass
class AdaptiveConfig:
    # Adaptive gains never exceed this fraction of each joint's stiff Kp (the paper relaxes
    # the default high gains; above them the held gain over-reacts between ticks).
    k_max_stiff_ratio: float = 1.0
    # B stays below this fraction of the explicit PD's stability limit at the plant step,
    # 2 I_drive / time_step (I_drive: the joint's reflected drive inertia).
    b_max_stability_ratio: float = 0.5
    # The QP's CoM task (paper eq. 14): CoM over the touching bodies' centre, damped
    # vertically; off: posture task only.
    com_task: bool = True
    # The QP runs at every plant step for this long after each impact (s), the control
    # period otherwise: the first milliseconds of an impact change e and edot faster than
    # a held gain can follow (beyond the paper); 0 = off.
    impact_window: float = 0.0
    # Torque guard (beyond the paper): between control ticks the gains are held while e
    # and edot move; at every plant step the held gains' PD torque on the selected joints
    # is predicted one step ahead (the measured state and the acceleration over the last
    # step), and where it exceeds torque_guard x the motor's limit the QP solves at this
    # step (an event-triggered tick; needs controller.impact_triggered_tick). So the
    # torque promise of eq. (12) holds at every plant step, not only at the ticks, at the
    # cost of the extra ticks (metric qp_guard_ticks). 1.02, not 1.0: the QP puts a torque
    # that its tasks want beyond the limit at the limit, and a guard at 1.0 then fires at
    # every step while it stays there (2138 guard ticks in one wall fall of the suite, 0
    # with 1.02; docs/method.md). None = off.
    torque_guard: Optional[float] = 1.02
    # When the impacted chains have no touching contact point (they bounced off), the gain
    # QP solves without contacts (the free-flight dynamics) instead of holding the last
    # gains (beyond the paper, which does not say; the held gains of a hand that left the
    # floor exceeded the torque limits in the push falls). false: hold them.
    airborne_qp: bool = True
    # An impact body stays in the gain QP's contacts for this long (s) after its last tick
    # above the impact force threshold: a pad that bounces off for a tick or two is still
    # the support it was, instead of a contact set that changes 20-24 times per second in
    # the push falls (beyond the paper); 0 = the paper's contacts, those touching now.
    contact_hold: float = 0.0
    # The gain QP's contact normals: "up", world up for every contact (the default), or
    # "surface", the normal of the environment face each touching body is on (the floor,
    # a box's side or top; docs/method.md, "The adaptive-gains controller"). "up" is wrong
    # on a wall (its friction cone lets the wall carry the hand's weight, its one-sided
    # velocity row bounds the hand's vertical speed instead of its speed into the wall),
    # but over the suite's wall falls "surface" lets the QP's torso-upright and CoM tasks
    # push the robot off the wall: 4 fewer head contacts, a 10 ms IMU median above stiff's
    # (docs/reproduction.md, "Contact normals on walls"). Floor-only falls are the same
    # with either.
    contact_normals: str = "up"
    # Motors that keep the stiff gains after an impact although their chain is selected:
    # they stay out of the gain QP's S on the posture frozen at their chain's impact
    # (beyond the paper, whose S is every joint of an impacting chain). The default: the
    # wrists. HRP-4's wrist drives (12.4 N m, pitch range +-0.72 rad) cannot carry a hand's
    # impact, whose contact force acts a few centimetres off their axes: with either gain
    # setting the wrist pitch brakes at its limit within 30 ms of the touch, so compliance
    # there buys no softness at the waist (10 ms IMU peak per fall unchanged at the median
    # over the suite's 48 pushes and 30 wall falls), while a compliant wrist, and the arm
    # folding over it, reach their stops: stop arrivals per push 3.75 -> 2.94 with the
    # wrists stiff (stiff method: 3.62), per wall fall 4.77 -> 4.37; the table falls 3.50
    # -> 3.70 (docs/reproduction.md, "Stiff wrists"). [] = the paper's S. A sole's ankle
    # joints are the other candidate measured (docs/method.md, "Phases"): not the default.
    stiff_motors: list[str] = dc.field(default_factory=lambda: [
        "R_WRIST_Y", "R_WRIST_P", "R_WRIST_R", "L_WRIST_Y", "L_WRIST_P", "L_WRIST_R"])
    # A torso-upright task in the QP (vector orientation of the torso's z axis; beyond the
    # paper): weight 0 = off.
    torso_weight: float = 10.0
    torso_kp: float = 50.0
    # A joint-limit damper task in the QP (tasks.JointLimitDamperTask; beyond the paper,
    # which rules out hard joint-limit constraints after an impact): a joint heading for a
    # position limit closer than limit_interaction_distance (rad) is asked to decelerate
    # so as to stop limit_safety_distance before it, with a weight growing from 0 to
    # limit_damper_weight; 0 = off.
    limit_damper_weight: float = 1000.0
    limit_interaction_distance: float = 0.35
    limit_safety_distance: float = 0.05
    # Which joints the damper acts on: "all" actuated joints, or the "selected" ones (the
    # gain QP's S; the default since 486761d: the others' torques are free in its model,
    # so their rows only shape the predicted motion and condition the QP worse: DAQP
    # iterates half as much in the forward push, docs/performance.md; over the fall suite
    # docs/reproduction.md, "Gain ablations").
    limit_damper_joints: str = "selected"
    # The non-selected motors whose torque the gain QP takes as their PD's (within
    # qp.pd_model_band of it) instead of free (beyond the paper): "none" (the paper),
    # "unchained" (the motors on no chain: HRP-4's chest and neck, which carry the trunk
    # when the hands land) or "non_selected" (every motor outside S that the stance does
    # not drive). The joint-limit damper's "selected" joints include them
    # (measured no better over the pushes: docs/reproduction.md, "Where the pushes' stop
    # arrivals come from").
    pd_model_joints: str = "none"
    # From the landing (the first impact of a body other than a sole) on, the motors on
    # no chain (HRP-4's chest and neck) are in the gain QP's S too, on the posture frozen
    # at the landing (the adaptive run's ImpactMonitor freezes them then, as with
    # controller.freeze_at_landing "unchained", which the other methods keep), so that
    # the QP's joint-limit damper and torque bounds act on the trunk, and it recovers with
    # the landed chains (beyond the paper, whose chains stop at the first branching
    # joint; docs/method.md, "Recovery after the absorption").
    select_unchained_at_landing: bool = True
    # The head's stopping dampers in the gain QP (tasks.PlaneClearanceDamperTask, one per
    # head collision sphere, against the nearest environment face within the interaction
    # distance: the floor, a wall, a table top), as the pre-impact stage has them (beyond
    # the paper): with the trunk in S from the landing, the QP, not the pre-impact stage,
    # drives the chest and neck that hold the head up. weight 0 = off.
    head_clearance_weight: float = 300.0
    head_clearance_interaction_distance: float = 0.4
    head_clearance_safety_distance: float = 0.05
    # The adaptive-gains QP (paper eqs. 10-15, docs/gain_qp.md); it runs at
    # controller.control_period. Beyond the paper, on by default (docs/method.md, "The
    # torque over the hold, and no servo-off joint"; ablation: benchmarks/campaigns/
    # gain_ablations.yaml): the torque bounded at the hold's ends for the accelerations
    # measured over the last hold (hold_torque_rows, hold_acceleration_gain 1),
    # K >= 0.2 K_max on every selected joint (engagement_floor), and the gain-rate term
    # (gain_rate_weight 1e4: the fall suite's drops lose their gain reversals, its pushes
    # keep their 10 ms peaks; docs/reproduction.md, "Gain ablations"; 3e7 with the
    # Clarabel fallback and the joint-limit damper at 3000 is measured over the suite and
    # not the default: docs/reproduction.md, "The gain-rate weight over the families").
    # The paper's QP:
    # scenarios/drop_1m_paper_qp.yaml turns them off.
    qp: GainQpConfig = dc.field(default_factory=lambda: GainQpConfig(
        hold_torque_rows=True, hold_acceleration_gain=1.0, engagement_floor=0.2,
        gain_rate_weight=1.0e4))
    # What follows the absorption of a feet-first landing (beyond the paper).
    stance: StanceConfig = dc.field(default_factory=StanceConfig)
    # What follows the absorption on the chains the stance does not take (beyond the paper).
    recovery: RecoveryConfig = dc.field(default_factory=RecoveryConfig)


@dc.dataclass
class FlightConfig:
    # In a feet-first flight (nothing has touched yet, nothing touches, the CoM descends
    # faster than min_descent_speed), a contactless whole-body QP places the soles where
    # the robot can stand on them at touchdown: level, flat, and with their centre under
    # the capture point it will have just after the impact, c + capture_point_gain * v /
    # (omega + V / h) horizontally (h: CoM height over the soles in the initial posture,
    # omega = sqrt(g / h), V: the predicted vertical touchdown speed; docs/method.md), at
    # the initial posture's offsets from the CoM. For every method: it precedes the gains, as the
    # pre-impact stage does (beyond the paper; docs/method.md, "Phases").
    enabled: bool = True
    min_descent_speed: float = 0.3
    # Feet first only: the waist's z axis within this angle (rad) of the vertical when the
    # flight starts (then it goes on to the touchdown).
    max_tilt: float = 0.35
    capture_point_gain: float = 1.0
    # Sole centre relative to the CoM (3 rows per sole).
    foot_kp: float = 300.0
    foot_weight: float = 10.0
    # Sole's z axis up.
    flat_kp: float = 300.0
    flat_weight: float = 10.0
    # Every joint lightly towards the nominal posture (the initial one in a drop).
    posture_kp: float = 10.0
    posture_weight: float = 0.1
    # The flight QP (the pre-impact QP's options; it runs at controller.control_period).
    # Its joints stay 0.2 rad inside their limits: the touchdown then bends them further.
    qp: PreImpactQpConfig = dc.field(
        default_factory=lambda: PreImpactQpConfig(joint_limit_margin=0.2))


@dc.dataclass
class ControllerConfig:
    # Gain strategy: stiff | oneshot | zero | adaptive.
    method: str = "stiff"
    # Period (s) of the controller (gains and references); the PD runs at the plant step.
    control_period: float = 0.005
    # Run an extra controller tick at the first plant step after a new impact (an
    # impact-detection interrupt), rather than waiting up to a control period.
    impact_triggered_tick: bool = True
    # Normal force (N) above which an impact body counts as touching.
    impact_force_threshold: float = 5.0
    # In a detected fall, a sole that touches the floor before any hand or knee has landed
    # is a support, not an impact: its leg keeps the pre-impact references and stiff gains
    # (docs/method.md, "Which contacts are impacts"). The paper's impact points are the
    # planned landing bodies; a foot re-touching while the robot tips over is not one.
    soles_support_until_landing: bool = True
    # Which motors hold the posture of the step before the landing (the first impact of a
    # body other than a sole), like a chain that has touched (q_ref frozen, v_ref 0, the
    # stiff gains off the selected chains), instead of following the pre-impact stage,
    # whose QP has only the soles as contacts and no longer predicts the body once the
    # hands carry it: "none" (each motor follows the pre-impact stage until its own
    # chain's impact; the default), "unchained" (the motors on no chain, which no impact
    # releases: HRP-4's chest and neck) or "all" (every motor: the pre-impact stage ends
    # there, and its head dampers with it). "unchained" takes another 25-35 % off the stop
    # arrivals of the pushes and wall falls but raises the table falls' 10 ms IMU peak by a third (the
    # trunk lands on the table as one rigid lever): docs/method.md, "The landing
    # posture's margin, and the trunk after the landing".
    freeze_at_landing: str = "none"
    # Default high gains (all methods before impact; non-selected joints after).
    stiff: GainTable = dc.field(default_factory=GainTable)
    oneshot: OneshotConfig = dc.field(default_factory=OneshotConfig)
    zero: ZeroConfig = dc.field(default_factory=ZeroConfig)
    # The pre-impact stage (paper IV-C): reshaping tasks in the whole-body QP, for every
    # method, from the detected fall until each chain's impact.
    reshaping: ReshapingConfig = dc.field(default_factory=ReshapingConfig)
    # A feet-first flight (a drop): the soles placed for the touchdown, every method.
    flight: FlightConfig = dc.field(default_factory=FlightConfig)
    # The adaptive method (paper section V): its gain QP and the bounds of its gains.
    adaptive: AdaptiveConfig = dc.field(default_factory=AdaptiveConfig)


@dc.dataclass
class RecordingConfig:
    # Record the run in Meshcat and write recording.html.
    enabled: bool = True
    # Frames per second of the recorded animation.
    frames_per_second: float = 60.0
    # Contact forces as arrows (Drake's ContactVisualizer), this many newtons per metre of
    # arrow: the robot's weight is a 0.19 m arrow at 2000 N/m.
    contact_forces: bool = True
    contact_newtons_per_meter: float = 2000.0
    # Camera position relative to the release point on the floor (m); it looks at the point
    # 0.6 m above the release point.
    camera_offset: list[float] = dc.field(default_factory=lambda: [2.2, -2.6, 1.4])
    # Where a box (a wall, say) stands between that camera and the robot (its waist and head
    # above the release point), turn the offset about the vertical through the release point
    # by 15 degree steps, alternately either way, to the first clear direction.
    camera_clear_of_boxes: bool = True


@dc.dataclass
class StopAtRestConfig:
    # End the run once the robot has been at rest for `settle_time`, after its last impact
    # and after the last push has ended; `duration` is then the maximum. Campaign runs turn
    # it on (docs/campaigns.md). At rest: over the stretch, the waist and the CoM stay
    # within the thresholds below of where they were at its start (net motion, so that
    # the contact chatter of a robot lying on the floor does not count as motion).
    enabled: bool = False
    # How long the robot must stay put (s). An unstable stance diverges with a time
    # constant of about sqrt(z_com / g) = 0.25 s: it cannot stay put this long.
    settle_time: float = 1.0
    # Largest displacement of the waist over the stretch (m).
    base_translation: float = 0.01
    # Largest rotation of the waist over the stretch (rad).
    base_rotation: float = 0.02
    # Largest displacement of the centre of mass over the stretch (m).
    com_translation: float = 0.01


@dc.dataclass
class ActuatorsConfig:
    # Drive model (docs/impact_physics.md, "The drives"): "rigid", the rotor's inertia
    # reflected on its joint; "series_elastic", the rotor behind the gear's torsional
    # stiffness, the PD on the motor-side angle. The controllers' model stays rigid.
    model: str = "rigid"
    # series_elastic: gear torsional stiffness (N m/rad) per HRP-4 motor; a motor not listed
    # takes the K3 of the smallest Harmonic Drive CSF size whose momentary peak torque
    # covers its torque limit (fall_diagram.drives.HARMONIC_DRIVE_CSF).
    gear_stiffness: dict[str, float] = dc.field(default_factory=dict)
    # series_elastic: gear damping as a ratio of the rotor-on-spring mode's critical
    # damping, b = 2 zeta sqrt(k I_r).
    damping_ratio: float = 0.05


@dc.dataclass
class Scenario:
    # Simulated time (s).
    duration: float = 2.0
    model: ModelConfig = dc.field(default_factory=ModelConfig)
    initial: InitialConfig = dc.field(default_factory=InitialConfig)
    environment: EnvironmentConfig = dc.field(default_factory=EnvironmentConfig)
    # Drake's MultibodyPlantConfig (time_step, contact_model, discrete_contact_approximation, ...).
    plant: MultibodyPlantConfig = dc.field(default_factory=_default_plant_config)
    controller: ControllerConfig = dc.field(default_factory=ControllerConfig)
    actuators: ActuatorsConfig = dc.field(default_factory=ActuatorsConfig)
    # External pushes that start a fall (ExternallyAppliedSpatialForce).
    pushes: list[PushConfig] = dc.field(default_factory=list)
    fall_detection: FallDetectionConfig = dc.field(default_factory=FallDetectionConfig)
    recording: RecordingConfig = dc.field(default_factory=RecordingConfig)
    # End the run when the fall is over (at rest), before `duration`.
    stop_at_rest: StopAtRestConfig = dc.field(default_factory=StopAtRestConfig)
    # Output directory (relative to the current directory) when the command line gives none.
    output_dir: str = "out"
    # Filled by the loader: the scenario's name and the folder of its file (for relative paths).
    name: str = ""
    base_dir: str = ""
