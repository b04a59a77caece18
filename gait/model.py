"""The subject's planar 7-link MuJoCo walker, built in code with ``mujoco.MjSpec``.

Links: HAT (head-arms-trunk), and per leg thigh, shank and foot. The HAT is the
root, free in the sagittal plane (slide x, slide z, pitch). Every joint is a hinge
about the lateral axis with the clinical sign convention (flexion and
dorsiflexion positive):

=========  ==========================  =====================================
joint      positive direction          actuator
=========  ==========================  =====================================
hip        flexion (thigh forward)     impedance (both sides, biological)
knee       flexion                     impedance (healthy) / prosthetic knee
ankle      dorsiflexion (toe up)       impedance (healthy) / none: passive
=========  ==========================  =====================================

Root pitch is positive for a forward lean of the trunk.

Impedance actuators run the law inside MuJoCo: a general actuator with fixed gain
``K`` and affine bias ``[0, -K, -C]`` gives ``tau = K*ctrl - K*q - C*qdot``, i.e.
``tau = -K (q - theta_s) - C qdot`` with ``ctrl = theta_s``. Python only moves the
set-point (and, for the prosthetic knee, the gains when the phase changes).

Each foot touches the ground through a heel and a ball-of-foot sphere; a touch
sensor over the sole gives the vertical ground reaction force.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from gait.body import (
    HEEL_BEHIND_ANKLE_FRACTION,
    TOE_AHEAD_OF_ANKLE_FRACTION,
    BodyParameters,
    Link,
    body_parameters,
)

SIDES: tuple[str, str] = ("left", "right")

#: qpos / qvel addresses (the model has no free joint, so they coincide).
ROOT_X, ROOT_Z, ROOT_PITCH = 0, 1, 2
#: First qpos index of each leg's hip, knee, ankle.
LEG_QPOS = {"left": 3, "right": 6}
HIP, KNEE, ANKLE = 0, 1, 2

TIMESTEP_S = 0.001
#: Contact time constant of the foot spheres, s (softer than MuJoCo's 0.02 s default,
#: standing in for the heel pad and shoe).
FOOT_SOLREF = (0.055, 1.0)
FOOT_SPHERE_RADIUS_FRACTION = 0.012  # of stature
FOOT_FRICTION = 1.0
JOINT_RANGE_DEG = {"hip": (-60.0, 120.0), "knee": (-2.0, 130.0), "ankle": (-45.0, 40.0)}
#: Knee stop (time constant s, damping ratio): a hard mechanical stop, stiffer than
#: MuJoCo's 0.02 s default, which let a loaded knee sink 4-6 degrees past -2 degrees.
KNEE_LIMIT_SOLREF = (0.004, 1.0)
#: Actuator torque limit, N·m per kg of body mass (well above human peaks of 1-2 N·m/kg).
TORQUE_LIMIT_NM_PER_KG = 4.0
#: Prosthetic knee torque limit, N·m per kg of body mass.
PROSTHETIC_KNEE_TORQUE_LIMIT_NM_PER_KG = 2.0

FLOOR_GROUP, FOOT_GROUP = 1, 2


def joint_name(side: str, joint: str) -> str:
    """Joint (and actuator) name, e.g. ``knee_right``."""
    return f"{joint}_{side}"


def _inertial(body: Any, link: Link, direction: float) -> None:
    """Put ``link``'s COM along the body's z axis (``direction`` = -1: down)."""
    body.explicitinertial = True
    body.mass = link.mass_kg
    body.ipos = [0.0, 0.0, direction * link.com_from_proximal_m]
    inertia = link.inertia_kg_m2
    # Planar model: only the lateral (y) inertia matters; the others are kept equal
    # so the inertia is valid and isotropic.
    body.inertia = [inertia, inertia, inertia]


def _hinge(body: Any, name: str, axis_y: float, range_deg: tuple[float, float]) -> Any:
    joint = body.add_joint(
        name=name,
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=[0.0, axis_y, 0.0],
        range=np.deg2rad(range_deg),
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
    )
    return joint


def _visual_capsule(body: Any, length_m: float, radius_m: float, rgba: list[float]) -> None:
    body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0.0, 0.0, 0.0, 0.0, 0.0, -length_m],
        size=[radius_m, 0.0, 0.0],
        contype=0,
        conaffinity=0,
        rgba=rgba,
    )


def _add_leg(spec_hat: Any, body: BodyParameters, side: str, y_m: float) -> None:
    prosthetic = side == body.prosthetic_side
    shank_link = body.prosthetic_shank if prosthetic else body.shank
    foot_link = body.prosthetic_foot if prosthetic else body.foot
    skin = [0.85, 0.7, 0.6, 1.0]
    device = [0.3, 0.6, 0.3, 1.0]

    thigh = spec_hat.add_body(name=f"thigh_{side}", pos=[0.0, y_m, 0.0])
    _inertial(thigh, body.thigh, -1.0)
    _hinge(thigh, joint_name(side, "hip"), -1.0, JOINT_RANGE_DEG["hip"])
    _visual_capsule(thigh, body.thigh.length_m, 0.06 * body.thigh.length_m / 0.43, skin)

    shank = thigh.add_body(name=f"shank_{side}", pos=[0.0, 0.0, -body.thigh.length_m])
    _inertial(shank, shank_link, -1.0)
    knee = _hinge(shank, joint_name(side, "knee"), 1.0, JOINT_RANGE_DEG["knee"])
    knee.solref_limit = list(KNEE_LIMIT_SOLREF)
    _visual_capsule(shank, shank_link.length_m, 0.04, device if prosthetic else skin)

    foot = shank.add_body(name=f"foot_{side}", pos=[0.0, 0.0, -shank_link.length_m])
    foot.explicitinertial = True
    foot.mass = foot_link.mass_kg
    toe_x = TOE_AHEAD_OF_ANKLE_FRACTION * foot_link.length_m
    anatomical_heel_x = -HEEL_BEHIND_ANKLE_FRACTION * foot_link.length_m
    heel_x = -body.prosthetic_heel_behind_ankle_m if prosthetic else anatomical_heel_x
    heel_drop_m = body.prosthetic_heel_drop_m if prosthetic else 0.0
    # The COM is placed from the anatomical heel on both sides (the prosthetic heel's
    # extension is a light keel).
    foot.ipos = [anatomical_heel_x + foot_link.com_from_proximal_m, 0.0, -0.5 * body.ankle_height_m]
    foot.inertia = [foot_link.inertia_kg_m2] * 3
    ankle = _hinge(foot, joint_name(side, "ankle"), -1.0, JOINT_RANGE_DEG["ankle"])
    if prosthetic:
        ankle.stiffness = [body.ankle_stiffness_nm_per_rad, 0.0, 0.0]
        ankle.damping = [body.ankle_damping_nms_per_rad, 0.0, 0.0]
    radius = FOOT_SPHERE_RADIUS_FRACTION * body.height_m
    sole_z = -body.ankle_height_m
    for name, x, drop_m in (("heel", heel_x, heel_drop_m), ("toe", toe_x, 0.0)):
        foot.add_geom(
            name=f"{name}_{side}",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            pos=[x, 0.0, sole_z - drop_m + radius],
            size=[radius, 0.0, 0.0],
            contype=FOOT_GROUP,
            conaffinity=FLOOR_GROUP,
            solref=list(FOOT_SOLREF),
            friction=[FOOT_FRICTION, 0.005, 0.0001],
            rgba=device if prosthetic else skin,
        )
    foot.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0.5 * (heel_x + toe_x), 0.0, sole_z + 0.5 * body.ankle_height_m],
        size=[0.5 * (toe_x - heel_x), 0.03, 0.4 * body.ankle_height_m],
        contype=0,
        conaffinity=0,
        rgba=device if prosthetic else skin,
    )
    foot.add_site(name=f"ankle_{side}", pos=[0.0, 0.0, 0.0], size=[0.01, 0.0, 0.0])
    foot.add_site(
        name=f"sole_{side}",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0.5 * (heel_x + toe_x), 0.0, sole_z + radius],
        size=[0.5 * (toe_x - heel_x) + 2 * radius, 0.05, 2 * radius],
    )


def _impedance_actuator(spec: mujoco.MjSpec, joint: str, torque_limit_nm: float) -> None:
    """A general actuator with ``tau = K (ctrl - q) - C qdot`` (K, C set at run time)."""
    spec.add_actuator(
        name=joint,
        target=joint,
        trntype=mujoco.mjtTrn.mjTRN_JOINT,
        gaintype=mujoco.mjtGain.mjGAIN_FIXED,
        biastype=mujoco.mjtBias.mjBIAS_AFFINE,
        gainprm=[0.0] * 10,
        biasprm=[0.0] * 10,
        ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE,
        forcelimited=mujoco.mjtLimited.mjLIMITED_TRUE,
        forcerange=[-torque_limit_nm, torque_limit_nm],
    )


def actuated_joints(prosthetic_side: str) -> list[str]:
    """Names of the actuated joints, in actuator order (the prosthetic ankle is passive)."""
    names = []
    for side in SIDES:
        names += [joint_name(side, "hip"), joint_name(side, "knee")]
        if side != prosthetic_side:
            names.append(joint_name(side, "ankle"))
    return names


def build_spec(subject: Any) -> mujoco.MjSpec:
    """Build the (uncompiled) ``MjSpec`` of a subject's walker.

    Args:
        subject: a ``cohort.Subject`` (or a ``gait.body.BodyParameters``).

    Returns:
        The spec; ``spec.compile()`` gives the ``MjModel``.
    """
    body = subject if isinstance(subject, BodyParameters) else body_parameters(subject)
    spec = mujoco.MjSpec()
    spec.modelname = "kneestudy_walker"
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = 0  # inertias are set explicitly from the subject
    spec.option.timestep = TIMESTEP_S
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST

    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0.0, 0.0, 1.0],
        contype=FLOOR_GROUP,
        conaffinity=FOOT_GROUP,
        rgba=[0.8, 0.8, 0.8, 1.0],
    )
    hip_height = body.leg_length_m
    hat = spec.worldbody.add_body(name="hat", pos=[0.0, 0.0, hip_height])
    _inertial(hat, body.hat, +1.0)
    for name, kind, axis in (
        ("root_x", mujoco.mjtJoint.mjJNT_SLIDE, [1.0, 0.0, 0.0]),
        ("root_z", mujoco.mjtJoint.mjJNT_SLIDE, [0.0, 0.0, 1.0]),
        ("root_pitch", mujoco.mjtJoint.mjJNT_HINGE, [0.0, 1.0, 0.0]),
    ):
        hat.add_joint(name=name, type=kind, axis=axis)
    hat.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0.0, 0.0, 0.0, 0.0, 0.0, body.hat.length_m],
        size=[0.12, 0.0, 0.0],
        contype=0,
        conaffinity=0,
        rgba=[0.5, 0.5, 0.7, 1.0],
    )
    for side, y_m in zip(SIDES, (0.09, -0.09), strict=True):
        _add_leg(hat, body, side, y_m)

    limit = TORQUE_LIMIT_NM_PER_KG * body.mass_kg
    for name in actuated_joints(body.prosthetic_side):
        is_prosthetic_knee = name == joint_name(body.prosthetic_side, "knee")
        _impedance_actuator(
            spec,
            name,
            PROSTHETIC_KNEE_TORQUE_LIMIT_NM_PER_KG * body.mass_kg if is_prosthetic_knee else limit,
        )

    spec.add_sensor(
        name="com",
        type=mujoco.mjtSensor.mjSENS_SUBTREECOM,
        objtype=mujoco.mjtObj.mjOBJ_BODY,
        objname="hat",
    )
    spec.add_sensor(
        name="com_vel",
        type=mujoco.mjtSensor.mjSENS_SUBTREELINVEL,
        objtype=mujoco.mjtObj.mjOBJ_BODY,
        objname="hat",
    )
    for side in SIDES:
        spec.add_sensor(
            name=f"touch_{side}",
            type=mujoco.mjtSensor.mjSENS_TOUCH,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"sole_{side}",
        )
    for side in SIDES:
        spec.add_sensor(
            name=f"ankle_pos_{side}",
            type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"ankle_{side}",
        )
    return spec


#: sensordata layout: com xyz, com velocity xyz, touch left, touch right,
#: ankle left xyz, ankle right xyz.
SENSOR_COM_X, SENSOR_COM_Z = 0, 2
SENSOR_COM_VX = 3
SENSOR_TOUCH = {"left": 6, "right": 7}
SENSOR_ANKLE_X = {"left": 8, "right": 11}


def build_model(subject: Any) -> mujoco.MjModel:
    """Compile the subject's walker into an ``MjModel``."""
    return build_spec(subject).compile()
