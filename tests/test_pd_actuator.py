"""PdActuator unit tests: FixValue -> Eval -> assert (sign, clipping, zero gains, order)."""

import numpy as np
import pytest

from fall_diagram.systems.pd_actuator import PdActuator


def make(limits=(10.0, 20.0, 5.0), actuator_index=(0, 1, 2)):
    # 3 motors on a plant with nq = 4 (one unactuated position first), nv = 3.
    return PdActuator(
        q_index=np.array([1, 2, 3]), v_index=np.array([0, 1, 2]), num_positions=4,
        num_velocities=3, effort_limit=np.array(limits), actuator_index=np.array(actuator_index),
    )


def evaluate(pd, q, v, q_ref, v_ref, kp, kd):
    context = pd.CreateDefaultContext()
    pd.GetInputPort("state").FixValue(context, np.concatenate([[0.0], q, v]))
    for name, value in (("q_ref", q_ref), ("v_ref", v_ref), ("kp", kp), ("kd", kd)):
        pd.GetInputPort(name).FixValue(context, np.asarray(value, dtype=float))
    return (pd.GetOutputPort("actuation").Eval(context),
            pd.GetOutputPort("tau_unclipped").Eval(context))


def test_sign_and_value():
    pd = make(limits=(1e3, 1e3, 1e3))
    u, raw = evaluate(pd, q=[0.1, 0.0, -0.2], v=[1.0, 0.0, 0.0], q_ref=[0.2, 0.0, 0.0],
                      v_ref=[0.0, 0.5, 0.0], kp=[100, 100, 10], kd=[2, 4, 1])
    # tau = kp (q_ref - q) + kd (v_ref - v)
    np.testing.assert_allclose(raw, [100 * 0.1 - 2 * 1.0, 4 * 0.5, 10 * 0.2])
    np.testing.assert_allclose(u, raw)


def test_clipping_at_effort_limits():
    pd = make(limits=(10.0, 20.0, 5.0))
    u, raw = evaluate(pd, q=[0, 0, 0], v=[0, 0, 0], q_ref=[1.0, -1.0, 0.01],
                      v_ref=[0, 0, 0], kp=[1000, 1000, 100], kd=[0, 0, 0])
    np.testing.assert_allclose(raw, [1000, -1000, 1.0])
    np.testing.assert_allclose(u, [10.0, -20.0, 1.0])


def test_zero_gains_give_zero_torque():
    pd = make()
    u, raw = evaluate(pd, q=[0.3, -0.2, 1.0], v=[5, -5, 2], q_ref=[0, 0, 0], v_ref=[0, 0, 0],
                      kp=[0, 0, 0], kd=[0, 0, 0])
    assert not np.any(u) and not np.any(raw)


def test_actuation_is_scattered_into_actuator_order():
    pd = make(limits=(1e3, 1e3, 1e3), actuator_index=(2, 0, 1))
    u, raw = evaluate(pd, q=[0, 0, 0], v=[0, 0, 0], q_ref=[1, 2, 3], v_ref=[0, 0, 0],
                      kp=[1, 1, 1], kd=[0, 0, 0])
    np.testing.assert_allclose(raw, [1, 2, 3])
    np.testing.assert_allclose(u, [2, 3, 1])


def test_rejects_non_positive_limits():
    with pytest.raises(ValueError):
        make(limits=(10.0, 0.0, 5.0))
