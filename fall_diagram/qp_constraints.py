"""Constraint groups of the whole-body QPs, as objects: each writes its rows, in terms of
the generalized accelerations qdd, for the formulation that owns it to place.

- ``ContactVelocityRows``: the gain QP's eq. (11), the contact velocity after one control
  period within +-vbar, one- or two-sided, in three row forms, with an optional slack.
- ``ContactAccelerationRows``: the pre-impact QP's contact points that do not accelerate,
  one row per rigid-motion direction of each body's points (no redundant rows).
- ``JointLimitBounds``: joint position limits (horizon or damper form) and velocity limits
  as bounds on qdd.
- ``SelfCollisionDampers``: velocity dampers on the signed distances of robot geometry
  pairs (SceneGraph), rows J_d qdd >= b_d.

A group's rows are (A (rows x nv), lo, hi): lo <= A qdd <= hi.
"""

from typing import Sequence

import numpy as np
from pydrake.multibody.tree import JointIndex

from fall_diagram.qp_core import KV, ContactSet, contact_rotation, rigid_basis


class ContactVelocityRows:
    """Eq. (11): S_M ((-vbar - V)/dT <= J qdd + Jdot v <= (vbar - V)/dT).

    mode "body": the 6D spatial velocity of each contact body at the centroid of its
    points (the paper's S_M J, non-redundant); "3d": every point's velocity; "normal":
    every point's normal velocity. one_sided: only the velocity *into* the surface must
    fall to vbar within dT; along the surface and away from it the next velocity may stay
    at its current value when that exceeds vbar (rows of the linear part expressed in the
    contact frame (t1, t2, n), n last).

    The bounds are a box, so the frame of the rows matters. With the contact set's
    tangents "body" every row is in the contact frame (t1 along the body's x axis): the
    angular rows of "body" too (t1, t2: rolling, n: twisting), and the two-sided rows; the
    box turns with the body and the rows do not depend on the robot's heading. With
    tangents "world" (the construction up to 93473f8) the angular and two-sided rows are
    in the world's axes."""

    def __init__(self, contacts: ContactSet, mode: str, one_sided: bool, vbar: float,
                 vbar_angular: float):
        self.contacts = contacts
        self.mode = mode
        self.one_sided = bool(one_sided)
        nc, nb = contacts.nc, len(contacts.groups)
        self.rows = {"3d": 3 * nc, "normal": nc, "body": 6 * nb}[mode]
        # every row in the contact frames (tangents "body"), or the world's axes but the
        # one-sided linear rows ("world")
        self.contact_frames = contacts.tangents == "body"
        # rows along the contact normal (kept two-sided: no sinking into the surface)
        self.normal_rows = {"3d": np.arange(nc) * 3 + 2, "normal": np.arange(nc),
                            "body": np.arange(nb) * 6 + 5}[mode]
        if mode == "body":
            vb = np.empty(self.rows)
            for i in range(nb):
                vb[6 * i:6 * i + 3] = vbar_angular
                vb[6 * i + 3:6 * i + 6] = vbar
            self.vbar = vb
        else:
            self.vbar = np.full(self.rows, vbar)
        nv = contacts.Jc.shape[1]
        self.A = np.zeros((self.rows, nv))
        self.bias = np.zeros(self.rows)
        self._R3 = None  # (3nc, 3nc) world -> contact frames, per point
        self._R_body = None  # per body: world -> contact frame of its mean normal
        self._Nb = None  # (nc, 3nc) normal rows

    def _frames(self) -> None:
        contacts = self.contacts
        nc = contacts.nc
        normals = contacts.normals
        self._R3 = np.zeros((3 * nc, 3 * nc))
        self._Nb = np.zeros((nc, 3 * nc))
        t = contacts.tangents_W  # None: the world construction
        for i in range(nc):
            self._R3[3 * i:3 * i + 3, 3 * i:3 * i + 3] = contact_rotation(
                normals[i], None if t is None else t[i])
            self._Nb[i, 3 * i:3 * i + 3] = normals[i]
        self._R_body = [contact_rotation(normals[rows[::3] // 3].mean(axis=0),
                                         None if t is None else t[rows[0] // 3])
                        for (_, _, rows, _) in contacts.groups]

    def update(self, plant, ctx, v: np.ndarray, dT: float, normals_changed: bool):
        """The rows (A, lo, hi) at this tick (needs contacts.update_jacobians first)."""
        if normals_changed or self._R3 is None:
            self._frames()
        contacts, A, bias = self.contacts, self.A, self.bias
        if self.mode == "body":
            W = plant.world_frame()
            for i, (frame, _, _, centroid) in enumerate(contacts.groups):
                A[6 * i:6 * i + 6] = plant.CalcJacobianSpatialVelocity(
                    ctx, KV, frame, centroid, W, W)
                bias[6 * i:6 * i + 6] = plant.CalcBiasSpatialAcceleration(
                    ctx, KV, frame, centroid, W, W).get_coeffs()
                R = self._R_body[i]
                if self.contact_frames:
                    A[6 * i:6 * i + 3] = R @ A[6 * i:6 * i + 3]
                    bias[6 * i:6 * i + 3] = R @ bias[6 * i:6 * i + 3]
                if self.one_sided or self.contact_frames:
                    A[6 * i + 3:6 * i + 6] = R @ A[6 * i + 3:6 * i + 6]
                    bias[6 * i + 3:6 * i + 6] = R @ bias[6 * i + 3:6 * i + 6]
        elif self.mode == "3d":
            R = self._R3 if (self.one_sided or self.contact_frames) else None
            A[:] = contacts.Jc if R is None else R @ contacts.Jc
            bias[:] = contacts.Jdv if R is None else R @ contacts.Jdv
        else:
            A[:] = self._Nb @ contacts.Jc
            bias[:] = self._Nb @ contacts.Jdv
        V = A @ v
        vbar = self.vbar
        if self.one_sided:
            lo_v = np.minimum(-vbar, V)
            lo_v[self.normal_rows] = -vbar[self.normal_rows]
            lo = (lo_v - V) / dT - bias
            hi = (np.maximum(vbar, V) - V) / dT - bias
        else:
            lo = (-vbar - V) / dT - bias
            hi = (vbar - V) / dT - bias
        return A, lo, hi


class ContactAccelerationRows:
    """Contact points that do not accelerate: P (J_c qdd + Jdot_c v) = -k P J_c v, with P
    an orthonormal basis of the rigid-motion subspace of each body's points (6 rows for
    >= 3 non-collinear points, 5 for an edge, 3 for a point); or, in velocity form, the
    gain QP's |P (J_c v + dT (J_c qdd + Jdot_c v))| <= vbar."""

    def __init__(self, contacts: ContactSet):
        self.contacts = contacts
        self.bases = [rigid_basis(P) for _, P, _, _ in contacts.groups]
        self.rows = sum(b.shape[2] for b in self.bases)
        nv = contacts.Jc.shape[1]
        self.A = np.zeros((self.rows, nv))
        self.bias = np.zeros(self.rows)

    def update(self, ctx) -> tuple[np.ndarray, np.ndarray]:
        """(A, bias) with A qdd + bias the contact-subspace acceleration (needs
        contacts.update_jacobians first)."""
        contacts = self.contacts
        r0 = 0
        for (frame, _, rows, _), basis in zip(contacts.groups, self.bases):
            R = frame.CalcRotationMatrixInWorld(ctx).matrix()
            k, _, r = basis.shape
            Pw = np.einsum("ab,kbr->kar", R, basis).reshape(3 * k, r).T  # (r, 3k)
            self.A[r0:r0 + r] = Pw @ contacts.Jc[rows]
            self.bias[r0:r0 + r] = Pw @ contacts.Jdv[rows]
            r0 += r
        return self.A, self.bias


class JointLimitBounds:
    """Joint position and velocity limits of the single-dof joints as bounds on qdd.

    Position, mode "horizon": q_min + m <= q + v h + qdd h^2 / 2 <= q_max - m; mode
    "damper": the velocity damper of the next velocity, v + qdd dT >= -xi (d - d_s) /
    (d_i - d_s) when d = q - q_min < d_i (and mirrored). Velocity: |v + qdd h_v| <=
    scale v_max. Conflicting bounds (a state already beyond a limit): the position bounds
    win; conflicting position bounds: their midpoint."""

    def __init__(self, plant, config, control_period: float):
        self.config = cfg = config
        self.dT = float(control_period)
        qlo, qhi = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
        vlo, vhi = plant.GetVelocityLowerLimits(), plant.GetVelocityUpperLimits()
        jq, jv = [], []
        for i in range(plant.num_joints()):
            j = plant.get_joint(JointIndex(i))
            if j.num_positions() == 1 and j.num_velocities() == 1:
                jq.append(j.position_start())
                jv.append(j.velocity_start())
        self.q_index = np.array(jq, dtype=int)
        self.v_index = np.array(jv, dtype=int)
        m = cfg.joint_limit_margin
        self.q_min = qlo[self.q_index] + m
        self.q_max = qhi[self.q_index] - m
        self.v_min = cfg.velocity_limit_scale * vlo[self.v_index]
        self.v_max = cfg.velocity_limit_scale * vhi[self.v_index]

    @property
    def active(self) -> bool:
        return bool(self.config.joint_limits or self.config.velocity_limits)

    def bounds(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) of qdd at the joints' velocity indices (``v_index``)."""
        cfg = self.config
        qj, vj = q[self.q_index], v[self.v_index]
        lo = np.full(qj.shape, -np.inf)
        hi = np.full(qj.shape, np.inf)
        with np.errstate(invalid="ignore"):
            if cfg.joint_limits:
                if cfg.joint_limit_mode == "horizon":
                    h = cfg.joint_limit_horizon
                    lo_p = 2.0 * (self.q_min - qj - vj * h) / (h * h)
                    hi_p = 2.0 * (self.q_max - qj - vj * h) / (h * h)
                else:
                    di = cfg.joint_damper_interaction_distance
                    ds = cfg.joint_damper_safety_distance
                    xi, dT = cfg.joint_damper_gain, self.dT
                    d_lo = qj - self.q_min
                    d_hi = self.q_max - qj
                    lo_p = np.where(d_lo < di, (-xi * (d_lo - ds) / (di - ds) - vj) / dT,
                                    -np.inf)
                    hi_p = np.where(d_hi < di, (xi * (d_hi - ds) / (di - ds) - vj) / dT,
                                    np.inf)
                lo_p = np.where(np.isnan(lo_p), -np.inf, lo_p)
                hi_p = np.where(np.isnan(hi_p), np.inf, hi_p)
            else:
                lo_p = lo.copy()
                hi_p = hi.copy()
            if cfg.velocity_limits:
                hv = cfg.velocity_limit_horizon or self.dT
                lo = np.maximum(lo_p, (self.v_min - vj) / hv)
                hi = np.minimum(hi_p, (self.v_max - vj) / hv)
                lo = np.where(np.isnan(lo), lo_p, lo)
                hi = np.where(np.isnan(hi), hi_p, hi)
            else:
                lo, hi = lo_p, hi_p
        bad = lo > hi
        if bad.any():
            lo[bad], hi[bad] = lo_p[bad], hi_p[bad]
            bad = lo > hi
            mid = 0.5 * (lo + hi)
            lo[bad] = hi[bad] = mid[bad]
        return lo, hi


class SelfCollisionDampers:
    """Velocity dampers on robot geometry pairs: with d the signed distance (SceneGraph)
    and d_i > d_s, when d < d_i:  ddot + dT d_ddot >= -xi (d - d_s) / (d_i - d_s), i.e.
    J_d qdd >= (-xi (d - d_s) / (d_i - d_s) - ddot) / dT - Jdot_v_d.

    xi is the config's self_collision_damping, or (None) set per pair on entry into the
    interaction zone to the approach speed scaled to (d_i - d_s)/(d - d_s) plus an offset,
    so that the damper is feasible when it switches on (Tasks' CollisionConstr). That
    per-pair value is the caller's state (``update``'s `xi`, NaN: not set)."""

    def __init__(self, plant, config, control_period: float):
        self.plant = plant
        self.config = config
        self.dT = float(control_period)
        self._geometry: dict = {}

    def _geometry_of(self, inspector, gid):
        """(body frame, X_BG) of a geometry, cached."""
        g = self._geometry.get(gid)
        if g is None:
            body = self.plant.GetBodyFromFrameId(inspector.GetFrameId(gid))
            if body is None:
                raise ValueError(f"geometry {gid} is not on a body of the plant")
            g = (body.body_frame(), inspector.GetPoseInFrame(gid))
            self._geometry[gid] = g
        return g

    def distance_terms(self, ctx, query_object, pairs: Sequence[tuple],
                       within: float = np.inf):
        """(d, J_d, Jdot_v_d) of robot geometry pairs [(GeometryId A, GeometryId B)].

        d: (np,) signed distances (SceneGraph, unfiltered); J_d: (np, nv), d_dot = J_d v,
        the witness-point Jacobians along the witness normal n (from B toward A):
        J_d = n^T (J_Ca - J_Cb) with the witness points Ca, Cb fixed in their bodies;
        Jdot_v_d = n . (a_vp,Ca - a_vp,Cb) (the rotation of n is neglected). Pairs farther
        apart than `within` get NaN rows of J_d and Jdot_v_d (not computed)."""
        plant = self.plant
        W = plant.world_frame()
        inspector = query_object.inspector()
        d = np.empty(len(pairs))
        J = np.full((len(pairs), plant.num_velocities()), np.nan)
        b = np.full(len(pairs), np.nan)
        for i, (ga, gb) in enumerate(pairs):
            sdp = query_object.ComputeSignedDistancePairClosestPoints(ga, gb)
            d[i] = float(sdp.distance)
            if not d[i] < within:
                continue
            n = np.asarray(sdp.nhat_BA_W, dtype=float).reshape(3)
            if sdp.id_A == ga:
                p_a, p_b = sdp.p_ACa, sdp.p_BCb
            else:  # returned in the other order: the normal points toward gb
                p_a, p_b = sdp.p_BCb, sdp.p_ACa
                n = -n
            fa, X_a = self._geometry_of(inspector, ga)
            fb, X_b = self._geometry_of(inspector, gb)
            pa = X_a.multiply(np.asarray(p_a, dtype=float).reshape(3))
            pb = X_b.multiply(np.asarray(p_b, dtype=float).reshape(3))
            Ja = plant.CalcJacobianTranslationalVelocity(ctx, KV, fa, pa, W, W)
            Jb = plant.CalcJacobianTranslationalVelocity(ctx, KV, fb, pb, W, W)
            ba = plant.CalcBiasTranslationalAcceleration(ctx, KV, fa, pa, W, W).reshape(3)
            bb = plant.CalcBiasTranslationalAcceleration(ctx, KV, fb, pb, W, W).reshape(3)
            J[i] = n @ (Ja - Jb)
            b[i] = float(n @ (ba - bb))
        return d, J, b

    def update(self, ctx, query_object, pairs: Sequence[tuple], v: np.ndarray,
               xi: np.ndarray):
        """(A, lo, d): rows A qdd >= lo (inactive rows: zero, -inf) and the distances.
        xi (one per pair, updated in place): the automatic damping of each pair."""
        cfg = self.config
        di = cfg.self_collision_interaction_distance
        ds = cfg.self_collision_safety_distance
        # only the pairs inside the interaction distance get rows (and Jacobians)
        d, Jd, bd = self.distance_terms(ctx, query_object, pairs, within=di)
        A = np.zeros_like(Jd)
        lo = np.full(len(pairs), -np.inf)
        for i in range(len(pairs)):
            if not (d[i] < di and np.isfinite(Jd[i]).all()):
                xi[i] = np.nan
                continue
            ddot_i = float(Jd[i] @ v)
            if cfg.self_collision_damping is not None:
                xi_i = cfg.self_collision_damping
            else:
                if np.isnan(xi[i]):  # entering the interaction zone
                    gap = d[i] - ds
                    xi[i] = cfg.self_collision_damping_offset + (
                        max(0.0, -ddot_i) * (di - ds) / gap if gap > 1e-6 else 0.0)
                xi_i = xi[i]
            A[i] = Jd[i]
            lo[i] = (-xi_i * (d[i] - ds) / (di - ds) - ddot_i) / self.dT - bd[i]
        return A, lo, d
