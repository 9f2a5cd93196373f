"""Named layouts of the diagram's vector ports: each is defined once, here, and used by the
port's producer, its consumers, the logs and ``metrics.py``.

A layout is an ordered list of named fields, each one or more entries wide::

    FALL_STATE.size                      # 5
    FALL_STATE.index("detected")         # 0
    FALL_STATE.get(vector, "d_f")        # the 3 entries of the fall direction
    FALL_STATE.pack(detected=1.0, ...)   # a vector from named values (missing: defaults)

Layouts that depend on the robot (the contact forces per body) are built from its names
(``VectorLayout.of_names``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class VectorLayout:
    """An ordered list of named fields of a flat vector; each field has a width and a
    default value."""

    def __init__(self, name: str, fields: Sequence[tuple]):
        self.name = name
        self._slices: dict[str, slice] = {}
        self._defaults: list[float] = []
        start = 0
        for field in fields:
            key, width, default = field if len(field) == 3 else (*field, 0.0)
            if key in self._slices:
                raise ValueError(f"{name}: field '{key}' twice")
            self._slices[key] = slice(start, start + int(width))
            self._defaults += [float(default)] * int(width)
            start += int(width)
        self.size = start

    @staticmethod
    def of_names(name: str, names: Sequence[str], default: float = 0.0) -> "VectorLayout":
        """One entry per name."""
        return VectorLayout(name, [(n, 1, default) for n in names])

    @property
    def names(self) -> list[str]:
        return list(self._slices)

    def slice(self, key: str) -> slice:
        try:
            return self._slices[key]
        except KeyError:
            raise KeyError(f"{self.name} has no field '{key}' (fields: "
                           f"{', '.join(self._slices)})") from None

    def index(self, key: str) -> int:
        """The position of a one-entry field."""
        s = self.slice(key)
        if s.stop - s.start != 1:
            raise ValueError(f"{self.name}.{key} has {s.stop - s.start} entries: use slice()")
        return s.start

    def get(self, vector, key: str):
        """A field of a vector (or of every row of a log, vector shape (..., size)): a
        number for a one-entry field, an array otherwise."""
        s = self.slice(key)
        v = np.asarray(vector)[..., s]
        return v[..., 0] if s.stop - s.start == 1 else v

    def defaults(self) -> np.ndarray:
        return np.array(self._defaults, dtype=float)

    def pack(self, base=None, **values) -> np.ndarray:
        """A vector: `base` (or the defaults) with the named fields set."""
        out = self.defaults() if base is None else np.array(base, dtype=float, copy=True)
        for key, value in values.items():
            out[self.slice(key)] = value
        return out

    def __len__(self) -> int:
        return self.size

    def __repr__(self) -> str:
        return f"VectorLayout({self.name}: {', '.join(self._slices)})"


# FallDetector's fall_state.
FALL_STATE = VectorLayout("fall_state", [
    ("detected", 1, 0.0),  # 1 once a fall is detected (latched)
    ("t_d", 1, -1.0),  # detection time (s), -1 before
    ("d_f", 3, 0.0),  # fall direction (world, horizontal unit vector), eq. (2)
])

# RestDetector's rest_state.
REST_STATE = VectorLayout("rest_state", [
    ("at_rest", 1, 0.0),  # 1 while the robot stays within the rest thresholds
    ("rest_since", 1, -1.0),  # start time (s) of the current stretch at rest, -1 moving
    ("settled_at", 1, -1.0),  # time (s) the stretch reached settle_time, -1 before
    ("impacts_seen", 1, 0.0),  # impact bodies touched so far (a new one restarts it)
])

# PreImpactController's preimpact_status.
PREIMPACT_STATUS = VectorLayout("preimpact_status", [
    ("ticks", 1, 0.0),  # pre-impact QP ticks run since the start
    ("failures", 1, 0.0),  # failed ticks (the last references are held)
    ("success", 1, -1.0),  # last tick: 1 solved, 0 failed, -1 not run yet
    ("tick_ms", 1, 0.0),  # last tick: the whole PreImpactQp.solve() call
    ("limits_relaxed", 1, 0.0),  # ticks solved only with the joint limits relaxed
])

# AdaptiveGains' qp_status.
QP_STATUS = VectorLayout("qp_status", [
    ("active", 1, 0.0),  # 1 once a chain is compliant (the QP runs), else 0
    ("success", 1, -1.0),  # last tick: 1 solved, 0 failed (gains held), -1 none yet or held (no contact, airborne_qp off)
    ("failures", 1, 0.0),  # failures counted since the start
    ("ticks", 1, 0.0),  # QP ticks run since the start
    ("solve_ms", 1, 0.0),  # last tick: solver time
    ("update_ms", 1, 0.0),  # last tick: dynamics terms + in-place coefficient updates
    ("tick_ms", 1, 0.0),  # last tick: the whole GainQp.solve() call
    ("num_selected", 1, 0.0),  # |S|
    ("num_contacts", 1, 0.0),  # contact points given to the QP
    ("iterations", 1, -1.0),  # solver iterations (-1 when not reported)
    ("program_built", 1, 0.0),  # 1 when this tick built a new MathematicalProgram
    ("dynamics_ms", 1, 0.0),  # last tick: dynamics terms (H, C, Jacobians) only
    ("guard_ticks", 1, 0.0),  # ticks the torque guard started, since the start
])

# The landing plan as a vector (LandingPointSearch's landing_vector), per hand.
LANDING_HAND_FIELDS = (
    ("surface_index", 1, -1.0),  # index in the diagram's surfaces, -1 none
    ("mpip", 3, float("nan")),  # most probable impact point (world)
    ("bip", 3, float("nan")),  # best impact point (world)
    ("admissible", 1, 0.0),  # 1 when the BIP is inside the arm workspace polyhedron
    ("front", 1, 0.0),  # 1 for a front fall
)
LANDING_HAND = VectorLayout("landing_hand", LANDING_HAND_FIELDS)


def landing_layout(hands) -> VectorLayout:
    """The landing_vector: LANDING_HAND for each hand, fields named "<hand>.<field>",
    then "<hand>.paper_bip" (3) for each hand: the shoulder circle's BIP (paper IV-B),
    equal to "<hand>.bip" unless the time-reachable rule moved the BIP
    (``controller.reshaping.bip_reach_speed``). After the per-hand blocks, so that the
    logs written before it read the same."""
    return VectorLayout("landing_vector", [(f"{h}.{k}", w, d) for h in hands
                                           for k, w, d in LANDING_HAND_FIELDS]
                        + [(f"{h}.paper_bip", 3, float("nan")) for h in hands])

# LandingPointSearch's landing_status (with a search period).
LANDING_STATUS = VectorLayout("landing_status", [
    ("failures", 1, 0.0),  # searches that raised (the previous plan was held)
    ("first_failure_s", 1, -1.0),  # time (s) of the first, -1 none
])

# StanceController's stance_status.
# FlightController's flight_status.
FLIGHT_STATUS = VectorLayout("flight_status", [
    ("active", 1, 0.0),  # 1 while the flight QP places the soles (its references apply)
    ("ticks", 1, 0.0),  # flight QP ticks
    ("failures", 1, 0.0),  # failed flight ticks (the last references are held)
    ("tick_ms", 1, 0.0),  # last tick: the whole PreImpactQp.solve() call
    ("over", 1, 0.0),  # 1 once anything has touched: no flight from then on
])

STANCE_STATUS = VectorLayout("stance_status", [
    ("active", 1, 0.0),  # 1 while the stance (balance) controller has the whole body
    ("started_at", 1, -1.0),  # time (s) the stance started, -1 before
    ("ended", 1, 0.0),  # 1 once a non-sole impact ended the stance for good
    ("absorbed_since", 1, -1.0),  # since when the CoM has stopped descending (s), -1
    ("ticks", 1, 0.0),  # stance QP ticks
    ("failures", 1, 0.0),  # failed stance ticks (the last references are held)
    ("airborne_ticks", 1, 0.0),  # ticks with no sole loaded (references held still)
    ("tick_ms", 1, 0.0),  # last tick: the whole PreImpactQp.solve() call
    ("lean", 1, 0.0),  # 1 when the stance is a lean on an obstacle (hands on it)
])
