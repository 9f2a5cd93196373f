"""Tests of the project's HRP-4 model (models/hrp4/hrp4.urdf, fall_diagram.hrp4_model)."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import Role, SceneGraph, Sphere
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JointActuatorIndex

from fall_diagram import hrp4_model

REPO = Path(__file__).resolve().parents[1]
MODELS = REPO / "models"
URDF = MODELS / "hrp4" / "hrp4.urdf"
URL = "package://fall_diagram_models/hrp4/hrp4.urdf"
REFERENCE = REPO.parent / "shared" / "reference" / "hrp4.urdf"

# written out here, not imported: the test checks the model against the reference names
MOTORS = [
    "R_HIP_Y", "R_HIP_R", "R_HIP_P", "R_KNEE_P", "R_ANKLE_P", "R_ANKLE_R",
    "L_HIP_Y", "L_HIP_R", "L_HIP_P", "L_KNEE_P", "L_ANKLE_P", "L_ANKLE_R",
    "CHEST_P", "CHEST_Y", "NECK_Y", "NECK_P",
    "R_SHOULDER_P", "R_SHOULDER_R", "R_SHOULDER_Y", "R_ELBOW_P",
    "R_WRIST_Y", "R_WRIST_P", "R_WRIST_R",
    "L_SHOULDER_P", "L_SHOULDER_R", "L_SHOULDER_Y", "L_ELBOW_P",
    "L_WRIST_Y", "L_WRIST_P", "L_WRIST_R",
]


def _load(url: str | None = None, file: Path | None = None, text: str | None = None):
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    if url is not None:
        parser.package_map().AddPackageXml(str(MODELS / "package.xml"))
        (instance,) = parser.AddModelsFromUrl(url)
    elif file is not None:
        (instance,) = parser.AddModels(str(file))
    else:
        (instance,) = parser.AddModelsFromString(text, "urdf")
    plant.Finalize()
    return plant, instance, plant.CreateDefaultContext()


def _actuators(plant):
    return [plant.get_joint_actuator(JointActuatorIndex(i)) for i in range(plant.num_actuators())]


@pytest.fixture(scope="module")
def model():
    return _load(url=URL)


@pytest.fixture(scope="module")
def reference_tree():
    if not REFERENCE.is_file():
        pytest.skip("../shared/reference/hrp4.urdf not present: the public HRP-4 description "
                    "is not shipped with the project; it is only needed to re-check the "
                    "figures transcribed in fall_diagram/hrp4_model.py")
    return ET.parse(REFERENCE).getroot()


@pytest.fixture(scope="module")
def reference(reference_tree):
    """The reference loaded in Drake after stripping (in memory) its mesh geometry."""
    root = ET.fromstring(ET.tostring(reference_tree))
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    for joint in root.iter("joint"):
        for el in joint.findall("mimic"):
            joint.remove(el)
    return _load(text=ET.tostring(root, encoding="unicode"))


# --- the model itself --------------------------------------------------------------
def test_generated_file_is_up_to_date():
    assert URDF.read_text(encoding="utf-8") == hrp4_model.urdf_text(), (
        "models/hrp4/hrp4.urdf is stale: run python -m fall_diagram.hrp4_model")


def test_loads_via_package_url(model):
    plant, instance, _ = model
    assert plant.num_positions() == 37
    assert plant.num_velocities() == 36
    assert plant.num_actuators() == 30
    revolute = [plant.get_joint(j) for j in plant.GetJointIndices(instance)
                if plant.get_joint(j).type_name() == "revolute"]
    assert sorted(j.name() for j in revolute) == sorted(MOTORS)
    assert [plant.get_body(b).name() for b in plant.GetFloatingBaseBodies()] == ["body"]
    assert not plant.HasBodyNamed("base_link")


def test_actuators(model):
    plant, _, _ = model
    acts = _actuators(plant)
    assert [a.name() for a in acts] == MOTORS
    assert [a.joint().name() for a in acts] == MOTORS
    for a in acts:
        assert a.default_rotor_inertia() > 0
        assert a.default_gear_ratio() == 1.0
        assert a.default_reflected_inertia() == pytest.approx(hrp4_model.ROTOR_INERTIA[a.name()])
    assert acts[MOTORS.index("R_WRIST_P")].default_reflected_inertia() == pytest.approx(0.088)
    assert acts[MOTORS.index("R_HIP_P")].default_reflected_inertia() == pytest.approx(0.193)


def test_reflected_inertia_in_mass_matrix(model):
    plant, _, default_context = model
    context = default_context.Clone()
    M = plant.CalcMassMatrix(context)
    acts = _actuators(plant)
    for a in acts:
        a.SetRotorInertia(context, 0.0)
    M0 = plant.CalcMassMatrix(context)
    for a in acts:
        v = a.joint().velocity_start()
        assert M[v, v] - M0[v, v] == pytest.approx(hrp4_model.ROTOR_INERTIA[a.name()], abs=1e-12)


def test_fingers_lumped_mass_kept(model):
    plant, instance, context = model
    names = {plant.get_body(b).name() for b in plant.GetBodyIndices(instance)}
    assert not any(re.match(r"[RL]_(F\d\d|HAND_J\d)", n) for n in names)
    assert not any(re.match(r"[RL]_(F\d\d|HAND_J\d)", plant.get_joint(j).name())
                   for j in plant.GetJointIndices(instance))
    assert plant.CalcTotalMass(context) == pytest.approx(hrp4_model.total_mass(), rel=1e-12)
    assert plant.CalcTotalMass(context) == pytest.approx(38.05487735, abs=1e-6)
    hand = ["r_wrist", "R_HAND_J0_LINK", "R_HAND_J1_LINK"]
    hand += [f"R_F{i}{j}_LINK" for i in (2, 3, 4, 5) for j in (2, 3)]
    assert plant.GetBodyByName("r_wrist").default_mass() == pytest.approx(
        sum(hrp4_model.LINKS[n][0] for n in hand))


def test_frames(model):
    plant, _, context = model
    for frame, (parent, xyz) in hrp4_model.FRAMES.items():
        body = plant.GetBodyByName(frame)
        assert body.default_mass() == 0.0
        X = plant.CalcRelativeTransform(context, plant.GetFrameByName(parent), body.body_frame())
        np.testing.assert_allclose(X.translation(), xyz, atol=1e-12)
        np.testing.assert_allclose(X.rotation().matrix(), np.eye(3), atol=1e-12)
    for name in ["r_sole", "l_sole", "Accelerometer", "Gyro", "r_hand", "l_hand",
                 "r_knee", "l_knee", "r_shoulder", "l_shoulder"]:
        assert plant.HasBodyNamed(name)
    # Sole 0.093 below the ankle roll axis, the accelerometer as in the reference.
    X = plant.CalcRelativeTransform(context, plant.GetFrameByName("R_ANKLE_R_LINK"),
                                    plant.GetFrameByName("r_sole"))
    np.testing.assert_allclose(X.translation(), [0, 0, -0.093], atol=1e-12)
    X = plant.CalcRelativeTransform(context, plant.GetFrameByName("body"),
                                    plant.GetFrameByName("Accelerometer"))
    np.testing.assert_allclose(X.translation(), [-0.0325, 0, 0.1095], atol=1e-12)


def test_collision_geometry():
    plant = MultibodyPlant(0.001)
    scene_graph = SceneGraph()
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(MODELS / "package.xml"))
    parser.AddModelsFromUrl(URL)
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    ids = inspector.GetAllGeometryIds(Role.kProximity)
    assert len(ids) == len(hrp4_model.COLLISIONS)
    for gid in ids:
        friction = inspector.GetProximityProperties(gid).GetProperty("material", "coulomb_friction")
        assert friction.static_friction() == pytest.approx(0.7)
        assert friction.dynamic_friction() == pytest.approx(0.7)
    # Self-collision is filtered entirely.
    assert inspector.GetCollisionCandidates() == set()
    # Four sole spheres per foot with their lowest point in the sole plane z = 0.
    for sole in ("r_sole", "l_sole"):
        frame_id = plant.GetBodyFrameIdOrThrow(plant.GetBodyByName(sole).index())
        spheres = [g for g in inspector.GetGeometries(frame_id, Role.kProximity)
                   if isinstance(inspector.GetShape(g), Sphere)]
        assert len(spheres) == 4
        for g in spheres:
            z = inspector.GetPoseInFrame(g).translation()[2]
            assert z - inspector.GetShape(g).radius() == pytest.approx(0.0, abs=1e-12)
    assert len(inspector.GetAllGeometryIds(Role.kIllustration)) == len(hrp4_model.VISUALS)


def test_renamed_variant(tmp_path):
    name_map = {"R_KNEE_P": "rknee", "R_KNEE_P_LINK": "rknee_link", "body": "pelvis",
                "r_sole": "right_sole", "L_WRIST_R": "lwrist_roll"}
    path = tmp_path / "renamed" / "hrp4.urdf"
    hrp4_model.write_hrp4_urdf(path, name_map=name_map, visuals=False)
    plant, _, context = _load(file=path)
    assert plant.num_actuators() == 30 and plant.num_positions() == 37
    for old, new in name_map.items():
        assert not (plant.HasJointNamed(old) or plant.HasBodyNamed(old))
        assert plant.HasJointNamed(new) or plant.HasBodyNamed(new)
    names = [a.name() for a in _actuators(plant)]
    assert names == [name_map.get(m, m) for m in MOTORS]
    assert plant.GetJointByName("rknee").child_body().name() == "rknee_link"
    assert [plant.get_body(b).name() for b in plant.GetFloatingBaseBodies()] == ["pelvis"]
    assert plant.CalcTotalMass(context) == pytest.approx(hrp4_model.total_mass())
    with pytest.raises(ValueError):
        hrp4_model.urdf_text(name_map={"R_KNEE_P": "L_KNEE_P"})


# --- comparison with the reference description ---------------------------------------
def test_total_mass_vs_reference(model, reference_tree):
    plant, _, context = model
    ref_mass = sum(float(m.get("value")) for m in reference_tree.iter("mass"))
    assert plant.CalcTotalMass(context) == pytest.approx(ref_mass, rel=0.02)
    assert plant.CalcTotalMass(context) == pytest.approx(ref_mass, rel=1e-9)  # in fact exact


def test_joint_limits_vs_reference(model, reference_tree):
    plant, _, _ = model
    ref = {j.get("name"): j for j in reference_tree.iter("joint")}
    acts = {a.joint().name(): a for a in _actuators(plant)}
    for name in MOTORS:
        lim = ref[name].find("limit")
        joint = plant.GetJointByName(name)
        assert joint.position_lower_limits()[0] == float(lim.get("lower")), name
        assert joint.position_upper_limits()[0] == float(lim.get("upper")), name
        assert joint.velocity_upper_limits()[0] == float(lim.get("velocity")), name
        assert joint.velocity_lower_limits()[0] == -float(lim.get("velocity")), name
        assert acts[name].effort_limit() == float(lim.get("effort")), name
        np.testing.assert_array_equal(
            joint.revolute_axis(), [float(x) for x in ref[name].find("axis").get("xyz").split()])


def test_link_positions_vs_reference(model, reference):
    plant, instance, context = model
    ref_plant, ref_instance, ref_context = reference
    common = [plant.get_body(b).name() for b in plant.GetBodyIndices(instance)
              if ref_plant.HasBodyNamed(plant.get_body(b).name(), ref_instance)]
    assert len(common) == 37  # 31 moving links, r_/l_ankle, soles, IMU frames
    for name in common:
        p = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(name)).translation()
        p_ref = ref_plant.EvalBodyPoseInWorld(
            ref_context, ref_plant.GetBodyByName(name, ref_instance)).translation()
        assert np.linalg.norm(p - p_ref) < 0.01, name
        assert np.linalg.norm(p - p_ref) < 1e-9, name  # the same figures, in fact


def test_inertia_vs_reference(model, reference):
    """Centre of mass and the lumped wrist inertia equal the reference's (fingers at 0)."""
    plant, instance, context = model
    ref_plant, ref_instance, ref_context = reference
    np.testing.assert_allclose(plant.CalcCenterOfMassPositionInWorld(context),
                               ref_plant.CalcCenterOfMassPositionInWorld(ref_context), atol=1e-9)
    for side in ("r", "l"):
        wrist = plant.GetBodyByName(f"{side}_wrist")
        ref_wrist = ref_plant.GetBodyByName(f"{side}_wrist", ref_instance)
        ref_bodies = [ref_wrist.index()] + [
            b for b in ref_plant.GetBodyIndices(ref_instance)
            if re.match(rf"{side.upper()}_(F\d\d|HAND_J\d)_LINK$", ref_plant.get_body(b).name())]
        assert len(ref_bodies) == 11
        M_ref = ref_plant.CalcSpatialInertia(ref_context, ref_wrist.body_frame(), ref_bodies)
        M = plant.CalcSpatialInertia(context, wrist.body_frame(), [wrist.index()])
        assert M.get_mass() == pytest.approx(M_ref.get_mass(), rel=1e-12)
        np.testing.assert_allclose(M.get_com(), M_ref.get_com(), atol=1e-9)
        np.testing.assert_allclose(M.CalcRotationalInertia().CopyToFullMatrix3(),
                                   M_ref.CalcRotationalInertia().CopyToFullMatrix3(), atol=1e-9)
