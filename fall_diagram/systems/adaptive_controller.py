"""The adaptive-gains controller: the paper's section V QP solved every control tick."""

from __future__ import annotations


import numpy as np
from pydrake.multibody.tree import JointActuatorIndex

from fall_diagram.gain_qp import ContactPoint, GainQp
from fall_diagram.robot import Robot
from fall_diagram.systems.gain_controllers import GainController

# Layout of the qp_status output (one row per logged sample).
STATUS_FIELDS = (
    "active",  # 1 once a chain is compliant (the QP runs), else 0
    "success",  # last tick: 1 solved, 0 failed (gains held), -1 not run (no contact: held)
    "failures",  # failures counted since the start
    "ticks",  # QP ticks run since the start
    "solve_ms",  # last tick: solver time
    "update_ms",  # last tick: dynamics terms + in-place coefficient and bound updates
    "tick_ms",  # last tick: the whole GainQp.solve() call
    "num_selected",  # |S|
    "num_contacts",  # contact points given to the QP
    "iterations",  # solver iterations (-1 when not reported)
    "program_built",  # 1 when this tick built a new MathematicalProgram
    "dynamics_ms",  # last tick: dynamics terms (H, C, Jacobians) only
)
STATUS = {name: i for i, name in enumerate(STATUS_FIELDS)}


def body_contact_points(robot: Robot, k: int) -> list[ContactPoint]:
    """Predefined contact points of impact body k, in its frame: the bottom of each sole
    corner sphere (the sole plane), the centre of a knee or hand pad sphere."""
    spec = robot.impact_bodies[k]
    points = []
    for sphere in robot.contact_spheres.get(spec.name, []):
        p = np.array(sphere.p_BS, dtype=float)
        if spec.name.endswith("sole"):
            p = p - np.array([0.0, 0.0, sphere.radius])
        points.append(ContactPoint(body_name=robot.model_name(spec.body), p_BC=p.tolist()))
    return points


class AdaptiveGainController(GainController):
    """``GainController`` whose gains on the impacted chains come from the gain QP.

    .. pydrake_system::

        name: AdaptiveGainController
        input_ports:
        - state
        - impact_times
        - q_frozen
        - contact_forces
        output_ports:
        - q_ref
        - v_ref
        - kp
        - kd
        - qp_status

    Before any impact it is the stiff controller. From a body's impact on, the motors of its
    chain enter the selected set S: their q_ref is frozen at the posture just before the
    impact, v_ref = 0, and their K, B are the QP's decision variables every control tick
    (paper eqs. 10-15). Joints outside S keep the stiff gains. The QP's contacts are the
    predefined points (sole corners, knee and hand pads) of the impacted bodies that are
    touching now (normal force above the impact threshold). A failed tick (infeasible,
    numerical trouble, NaN input) keeps the last successful gains of each selected motor, or
    the stiff gains for a motor that has none yet, and is counted in ``qp_status``.
    """

    def __init__(self, robot: Robot, q_init, kp_stiff, kd_stiff, controller_config, scenario,
                 reshaper=None):
        step = scenario.plant.time_step if controller_config.impact_triggered_tick else None
        super().__init__(robot, q_init, kp_stiff, kd_stiff, controller_config.control_period,
                         step, reshaper)
        self._qp_config = controller_config.adaptive.qp
        self._control_period = controller_config.control_period
        self._threshold = controller_config.impact_force_threshold
        plant = robot.plant
        drive_inertia = np.array([
            plant.get_joint_actuator(JointActuatorIndex(int(a))).default_reflected_inertia()
            for a in robot.actuator_index
        ])
        self.k_max = controller_config.adaptive.k_max_stiff_ratio * self.kp_stiff
        self.b_max = (controller_config.adaptive.b_max_stability_ratio * 2.0 * drive_inertia
                      / scenario.plant.time_step)
        self._status_index = self.DeclareDiscreteState(
            np.array([0, -1, 0, 0, 0, 0, 0, 0, 0, -1, 0, 0], dtype=float)
        )
        self._last_kp_index = self.DeclareDiscreteState(np.full(robot.nu, np.nan))
        self._last_kd_index = self.DeclareDiscreteState(np.full(robot.nu, np.nan))
        self.DeclareStateOutputPort("qp_status", self._status_index)
        self._plant_context = robot.plant.CreateDefaultContext()
        self._qps: dict[tuple[int, ...], GainQp] = {}  # one QP per selected set S
        self._contact_points = [body_contact_points(robot, k)
                                for k in range(len(robot.impact_bodies))]
        self._inject_failure_after: float | None = None
        self._com_task = controller_config.adaptive.com_task

    # --- helpers -----------------------------------------------------------------------
    def _qp_for(self, selected: tuple[int, ...]) -> GainQp:
        qp = self._qps.get(selected)
        if qp is None:
            joints = [self.robot.model_name(self.robot.motors[i]) for i in selected]
            sel = np.array(selected, dtype=int)
            qp = GainQp(self.robot.plant, self._qp_config,
                        control_period=self._control_period, selected_joints=joints,
                        k_max_S=self.k_max[sel], b_max_S=self.b_max[sel])
            self._qps[selected] = qp
        return qp

    def inject_failure_after(self, t: float) -> None:
        """Test hook: from time t on, give the QP a NaN state (a sensor fault) every tick."""
        self._inject_failure_after = float(t)

    # --- the control tick --------------------------------------------------------------
    def compute(self, context, discrete_state, x, impact_times, q_frozen, nominal):
        robot = self.robot
        status = context.get_discrete_state(self._status_index).get_value().copy()
        touched = np.flatnonzero(impact_times >= 0)
        q_ref, v_ref = self.references(q_frozen, nominal)
        kp, kd = self.kp_stiff.copy(), self.kd_stiff.copy()
        if len(touched) == 0:
            return q_ref, v_ref, kp, kd
        forces = self.contact_forces_port.Eval(context)
        selected = tuple(robot.chain_motors_of_bodies(list(touched)))
        in_contact = [k for k in touched if forces[k] > self._threshold]
        points = [p for k in in_contact for p in self._contact_points[k]]
        x_qp = np.array(x, dtype=float)
        if self._inject_failure_after is not None and context.get_time() >= self._inject_failure_after:
            x_qp[:] = np.nan
        robot.plant.SetPositionsAndVelocities(self._plant_context, np.nan_to_num(x_qp))
        if not points or not np.all(np.isfinite(x_qp)):
            solution = None
        else:
            solution = self._qp_for(selected).solve(
                self._plant_context, points,
                self._to_actuators(q_ref), self._to_actuators(v_ref),
                self._to_actuators(q_ref), self._com_target(in_contact),
            )
        last_kp = context.get_discrete_state(self._last_kp_index).get_value().copy()
        last_kd = context.get_discrete_state(self._last_kd_index).get_value().copy()
        sel = np.array(selected, dtype=int)
        ok = solution is not None and solution.success
        airborne = not points  # bounced off: no contact for the QP; hold, not a failure
        if ok:  # K, B >= 0 hold to the solver's tolerance: clip its -1e-10s
            last_kp[sel] = np.maximum(solution.K_S, 0.0)
            last_kd[sel] = np.maximum(solution.B_S, 0.0)
        elif not airborne:
            status[STATUS["failures"]] += 1
        # selected motors: this tick's gains, else the last feasible ones, else stiff
        have = sel[np.isfinite(last_kp[sel])]
        kp[have], kd[have] = last_kp[have], last_kd[have]
        status[STATUS["active"]] = 1
        status[STATUS["success"]] = 1 if ok else (-1 if airborne else 0)
        status[STATUS["ticks"]] += 1
        if solution is not None:
            status[STATUS["solve_ms"]] = solution.solve_time * 1e3
            status[STATUS["update_ms"]] = solution.update_time * 1e3
            status[STATUS["tick_ms"]] = solution.total_time * 1e3
            status[STATUS["iterations"]] = (
                solution.iterations if solution.iterations is not None else -1
            )
            status[STATUS["program_built"]] = 1 if solution.program_built else 0
            status[STATUS["dynamics_ms"]] = solution.dynamics_time * 1e3
        else:
            status[STATUS["solve_ms"]] = status[STATUS["update_ms"]] = 0.0
            status[STATUS["tick_ms"]] = 0.0
        status[STATUS["num_selected"]] = len(selected)
        status[STATUS["num_contacts"]] = len(points)
        discrete_state.get_mutable_vector(self._status_index).SetFromVector(status)
        discrete_state.get_mutable_vector(self._last_kp_index).SetFromVector(last_kp)
        discrete_state.get_mutable_vector(self._last_kd_index).SetFromVector(last_kd)
        return q_ref, v_ref, kp, kd

    def _com_target(self, in_contact: list[int]):
        """CoM set-point (paper eq. 14's CoM task): horizontally over the centre of the
        touching impact bodies (the support), vertically where it is now, so that on z
        only the task's damping acts (it asks the QP to stop the CoM's fall, not to lift
        it). None (no CoM task) when the scenario turns it off."""
        if not self._com_task or not in_contact:
            return None
        ctx = self._plant_context
        plant = self.robot.plant
        p_support = np.mean([
            self.robot.body(self.robot.impact_bodies[k].body).EvalPoseInWorld(ctx).translation()
            for k in in_contact], axis=0)
        com = plant.CalcCenterOfMassPositionInWorld(ctx)
        return np.array([p_support[0], p_support[1], com[2]])

    def _to_actuators(self, motor_vector: np.ndarray) -> np.ndarray:
        out = np.empty(self.robot.nu)
        out[self.robot.actuator_index] = motor_vector
        return out

    # --- metrics -----------------------------------------------------------------------
    @staticmethod
    def status_metrics(logs: dict[str, np.ndarray]) -> dict:
        """QP metrics from the logged qp_status (one row per plant step)."""
        s = logs["qp_status"]
        ticks = s[:, STATUS["ticks"]]
        new_tick = np.flatnonzero(np.diff(np.concatenate([[0.0], ticks])) > 0)
        rows = s[new_tick]
        solved = rows[rows[:, STATUS["success"]] == 1]
        m = {
            "qp_ticks": int(ticks[-1]) if len(ticks) else 0,
            "qp_failures": int(s[-1, STATUS["failures"]]) if len(s) else 0,
        }

        def stats(name: str, data: np.ndarray) -> None:
            m[f"{name}_median"] = float(np.median(data)) if len(data) else None
            m[f"{name}_p99"] = float(np.percentile(data, 99)) if len(data) else None

        stats("qp_solve_ms", solved[:, STATUS["solve_ms"]])
        stats("qp_update_ms", solved[:, STATUS["update_ms"]])
        stats("qp_dynamics_ms", solved[:, STATUS["dynamics_ms"]])
        stats("qp_tick_ms", solved[:, STATUS["tick_ms"]])
        m["qp_programs_built"] = int(rows[:, STATUS["program_built"]].sum()) if len(rows) else 0
        return m
