"""The subject's MuJoCo model: masses, lengths, inertias, structure, impedance law."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from kneestudy.gait import build_model, build_spec
from kneestudy.gait.body import body_parameters
from kneestudy.gait.model import (
    COM_SENSOR,
    HAT_BODY,
    SIDES,
    ModelIndex,
    actuated_joints,
    ankle_sensor_name,
    joint_name,
)

#: The walker's joints, in model order.
WALKER_JOINTS = [
    "root_x", "root_z", "root_pitch",
    "hip_left", "knee_left", "ankle_left",
    "hip_right", "knee_right", "ankle_right",
]  # fmt: skip


def test_segment_masses_sum_to_body_mass(default_subject):
    model = build_model(default_subject)
    body = body_parameters(default_subject)
    assert model.body_mass.sum() == pytest.approx(body.mass_kg, rel=1e-12)
    # The intact limb carries the subject's own segment masses.
    intact = default_subject.intact_side
    assert model.body(f"thigh_{intact}").mass[0] == pytest.approx(default_subject.thigh_mass_kg)
    assert model.body(f"shank_{intact}").mass[0] == pytest.approx(default_subject.shank_mass_kg)
    assert model.body(f"foot_{intact}").mass[0] == pytest.approx(default_subject.foot_mass_kg)
    assert model.body("hat").mass[0] == pytest.approx(default_subject.hat_mass_kg)
    # The prosthesis is lighter than the limb it replaces.
    side = default_subject.amputation_side
    assert model.body(f"shank_{side}").mass[0] < default_subject.shank_mass_kg


def test_lengths_and_inertias_match_the_subject(default_subject):
    model = build_model(default_subject)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    side = default_subject.intact_side
    hip = data.xpos[model.body(f"thigh_{side}").id]
    knee = data.xpos[model.body(f"shank_{side}").id]
    ankle = data.xpos[model.body(f"foot_{side}").id]
    assert np.linalg.norm(hip - knee) == pytest.approx(default_subject.thigh_length_m)
    assert np.linalg.norm(knee - ankle) == pytest.approx(default_subject.shank_length_m)
    thigh = model.body(f"thigh_{side}")
    expected = default_subject.thigh_mass_kg * default_subject.thigh_radius_of_gyration_m**2
    assert thigh.inertia[1] == pytest.approx(expected)
    assert -thigh.ipos[2] == pytest.approx(default_subject.thigh_com_from_proximal_m)
    # The foot's COM lies the subject's distance ahead of its heel contact.
    foot = model.body(f"foot_{side}")
    heel = model.geom(f"heel_{side}")
    assert foot.ipos[0] - heel.pos[0] == pytest.approx(default_subject.foot_com_from_proximal_m)


def test_structure_joints_actuators_and_passive_ankle(left_subject):
    model = build_model(left_subject)
    joints = [model.joint(i).name for i in range(model.njnt)]
    assert joints == WALKER_JOINTS
    actuators = [model.actuator(i).name for i in range(model.nu)]
    assert actuators == actuated_joints("left")
    assert "ankle_left" not in actuators  # the prosthetic ankle is passive
    ankle = model.joint("ankle_left")
    assert ankle.stiffness[0] == pytest.approx(left_subject.prosthetic_ankle_stiffness_nm_per_rad)
    assert model.dof_damping[ankle.dofadr[0]] == pytest.approx(
        left_subject.prosthetic_ankle_damping_nms_per_rad
    )
    assert model.opt.timestep == pytest.approx(0.001)


@pytest.mark.parametrize(
    ("stiffness", "setpoint_deg", "damping", "angle_deg", "velocity"),
    [(120.0, 5.0, 4.0, 30.0, -2.0), (20.0, 60.0, 0.1, 10.0, 3.0), (300.0, 0.0, 20.0, -1.0, 0.5)],
)
def test_impedance_actuator_is_the_impedance_law(
    default_subject, stiffness, setpoint_deg, damping, angle_deg, velocity
):
    """Oracle: the actuator's force equals tau = -K (q - theta_s) - C qdot."""
    model = build_model(default_subject)
    data = mujoco.MjData(model)
    knee = f"knee_{default_subject.amputation_side}"
    actuator = model.actuator(knee).id
    model.actuator_gainprm[actuator, 0] = stiffness
    model.actuator_biasprm[actuator, 1:3] = (-stiffness, -damping)
    joint = model.joint(knee)
    data.qpos[joint.qposadr[0]] = np.deg2rad(angle_deg)
    data.qvel[joint.dofadr[0]] = velocity
    data.ctrl[actuator] = np.deg2rad(setpoint_deg)
    mujoco.mj_forward(model, data)
    expected = -stiffness * np.deg2rad(angle_deg - setpoint_deg) - damping * velocity
    assert data.actuator_force[actuator] == pytest.approx(expected, rel=1e-9)


def test_spec_writes_mjcf_that_mujoco_reads_back(default_subject):
    spec = build_spec(default_subject)
    model = spec.compile()
    reloaded = mujoco.MjModel.from_xml_string(spec.to_xml())
    assert reloaded.nbody == model.nbody
    assert reloaded.body_mass.sum() == pytest.approx(model.body_mass.sum())


def _assert_index_matches_names(model: mujoco.MjModel, index: ModelIndex) -> None:
    """Every address of ``index`` is the one MuJoCo's named accessors give."""
    for name in index.qpos:
        assert index.qpos[name] == model.joint(name).qposadr[0], name
        assert index.qvel[name] == model.joint(name).dofadr[0], name
    for name in index.sensor:
        assert index.sensor[name] == model.sensor(name).adr[0], name
    for addresses, element in (
        (index.actuator, model.actuator),
        (index.geom, model.geom),
        (index.body, model.body),
        (index.site, model.site),
    ):
        for name in addresses:
            assert addresses[name] == element(name).id, name
    kinds = (index.qpos, index.qvel, index.sensor, index.actuator, index.geom, index.body)
    # Plain ints: the walker's hot loop indexes memoryviews with them.
    assert all(type(i) is int for addresses in (*kinds, index.site) for i in addresses.values())


def _pose(model: mujoco.MjModel, index: ModelIndex) -> mujoco.MjData:
    """A walker pose (every joint moved), set by name and forwarded."""
    data = mujoco.MjData(model)
    for i, name in enumerate(WALKER_JOINTS):
        data.qpos[index.qpos[name]] = 0.05 * (i + 1)
        data.qvel[index.qvel[name]] = -0.1 * (i + 1)
    mujoco.mj_forward(model, data)
    return data


def test_index_resolves_every_element_by_name(left_subject):
    model = build_model(left_subject)
    index = ModelIndex.from_model(model)
    _assert_index_matches_names(model, index)
    assert list(index.qpos) == WALKER_JOINTS
    assert list(index.actuator) == actuated_joints("left")
    assert list(index.sensor) == [
        "com", "com_vel", "touch_left", "touch_right", "ankle_pos_left", "ankle_pos_right",
    ]  # fmt: skip
    assert set(index.geom) == {"floor", "heel_left", "toe_left", "heel_right", "toe_right"}
    # Oracle: the sensors read at their addresses are the quantities they are named after.
    data = _pose(model, index)
    com = data.sensordata[index.sensor[COM_SENSOR] : index.sensor[COM_SENSOR] + 3]
    np.testing.assert_array_equal(com, data.subtree_com[index.body[HAT_BODY]])
    for side in SIDES:
        ankle = index.sensor[ankle_sensor_name(side)]
        np.testing.assert_array_equal(
            data.sensordata[ankle : ankle + 3], data.site_xpos[index.site[f"ankle_{side}"]]
        )
        knee = joint_name(side, "knee")
        assert data.qpos[index.qpos[knee]] == data.joint(knee).qpos[0]


def test_index_follows_elements_added_ahead(default_subject, build_model_with_extras_ahead):
    """An element added ahead moves every address; resolved by name, the reads stay the same."""
    plain = build_model(default_subject)
    extended = build_model_with_extras_ahead(default_subject)
    before, after = ModelIndex.from_model(plain), ModelIndex.from_model(extended)
    _assert_index_matches_names(extended, after)
    kinds = ("qpos", "qvel", "sensor", "actuator", "geom", "body", "site")
    for kind in kinds:
        old, new = getattr(before, kind), getattr(after, kind)
        walker = [name for name in old if name != "world"]  # the world body stays body 0
        extras = [new[name] for name in new if name.startswith("extra_")]
        assert min(extras) < min(new[name] for name in walker), kind
        for name in walker:
            assert new[name] > old[name], (kind, name)
    # The same pose set by name reads the same sensor values by name.
    plain_data, extended_data = _pose(plain, before), _pose(extended, after)
    for name in before.sensor:
        dim = plain.sensor(name).dim[0]
        np.testing.assert_allclose(
            extended_data.sensordata[after.sensor[name] : after.sensor[name] + dim],
            plain_data.sensordata[before.sensor[name] : before.sensor[name] + dim],
            rtol=0.0,
            atol=1e-12,
            err_msg=name,
        )


def test_index_names_a_missing_element(default_subject):
    index = ModelIndex.from_model(build_model(default_subject))
    with pytest.raises(
        KeyError, match=r"the model has no joint named 'knee_middle' \(its joint names: root_x"
    ):
        index.qpos["knee_middle"]
