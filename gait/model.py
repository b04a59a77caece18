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

Every element the walker reads or drives is named (the names below, ``joint_name`` and the
other name functions) and addressed by name: ``ModelIndex.from_model`` resolves each name to
its place in MuJoCo's arrays (``qpos``, ``qvel``, ``sensordata``, ``ctrl``, the geom, body and
site ids) once per compiled model, so an element added anywhere moves the addresses and the
code follows.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from kneestudy.gait.body import (
    HEEL_BEHIND_ANKLE_FRACTION,
    TOE_AHEAD_OF_ANKLE_FRACTION,
    BodyParameters,
    Link,
    body_parameters,
)

SIDES: tuple[str, str] = ("left", "right")

#: Names of the root's joints: forward slide (m), vertical slide (m, 0 at the built
#: hip height), trunk pitch (rad, forward lean positive).
ROOT_X_JOINT, ROOT_Z_JOINT, ROOT_PITCH_JOINT = "root_x", "root_z", "root_pitch"
#: Names of the sensors on the HAT's subtree: the whole body's COM position (m, xyz) and
#: linear velocity (m/s, xyz).
COM_SENSOR, COM_VELOCITY_SENSOR = "com", "com_vel"
#: The HAT body, the root of the walker.
HAT_BODY = "hat"
#: Contact spheres of a foot (see ``foot_sphere_name``).
FOOT_SPHERES: tuple[str, str] = ("heel", "toe")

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


def foot_sphere_name(sphere: str, side: str) -> str:
    """Geom name of a foot's contact sphere (one of ``FOOT_SPHERES``), e.g. ``heel_right``."""
    return f"{sphere}_{side}"


def touch_sensor_name(side: str) -> str:
    """Name of the touch sensor under a sole (vertical GRF, N, one value), e.g. ``touch_left``."""
    return f"touch_{side}"


def ankle_sensor_name(side: str) -> str:
    """Name of the ankle-site position sensor (world frame, m, xyz), e.g. ``ankle_pos_left``."""
    return f"ankle_pos_{side}"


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
    for sphere, x, drop_m in zip(FOOT_SPHERES, (heel_x, toe_x), (heel_drop_m, 0.0), strict=True):
        foot.add_geom(
            name=foot_sphere_name(sphere, side),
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
    hat = spec.worldbody.add_body(name=HAT_BODY, pos=[0.0, 0.0, hip_height])
    _inertial(hat, body.hat, +1.0)
    for name, kind, axis in (
        (ROOT_X_JOINT, mujoco.mjtJoint.mjJNT_SLIDE, [1.0, 0.0, 0.0]),
        (ROOT_Z_JOINT, mujoco.mjtJoint.mjJNT_SLIDE, [0.0, 0.0, 1.0]),
        (ROOT_PITCH_JOINT, mujoco.mjtJoint.mjJNT_HINGE, [0.0, 1.0, 0.0]),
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
        name=COM_SENSOR,
        type=mujoco.mjtSensor.mjSENS_SUBTREECOM,
        objtype=mujoco.mjtObj.mjOBJ_BODY,
        objname=HAT_BODY,
    )
    spec.add_sensor(
        name=COM_VELOCITY_SENSOR,
        type=mujoco.mjtSensor.mjSENS_SUBTREELINVEL,
        objtype=mujoco.mjtObj.mjOBJ_BODY,
        objname=HAT_BODY,
    )
    for side in SIDES:
        spec.add_sensor(
            name=touch_sensor_name(side),
            type=mujoco.mjtSensor.mjSENS_TOUCH,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"sole_{side}",
        )
    for side in SIDES:
        spec.add_sensor(
            name=ankle_sensor_name(side),
            type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"ankle_{side}",
        )
    return spec


def build_model(subject: Any) -> mujoco.MjModel:
    """Compile the subject's walker into an ``MjModel`` (address it with ``ModelIndex``)."""
    return build_spec(subject).compile()


class ElementAddresses(Mapping[str, int]):
    """Read-only map from the names of one kind of model element to their addresses.

    A missing name raises a ``KeyError`` that says which kind of element it was and lists
    the names the model has.

    Args:
        kind: the element kind, for messages (``"joint"``, ``"sensor"``...).
        addresses: name -> address.
    """

    __slots__ = ("_addresses", "_kind")

    def __init__(self, kind: str, addresses: Mapping[str, int]) -> None:
        self._kind = kind
        self._addresses = dict(addresses)

    def __getitem__(self, name: str) -> int:
        try:
            return self._addresses[name]
        except KeyError:
            known = ", ".join(self._addresses) or "none"
            raise KeyError(
                f"the model has no {self._kind} named {name!r} (its {self._kind} names: {known})"
            ) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._addresses)

    def __len__(self) -> int:
        return len(self._addresses)

    def __repr__(self) -> str:
        return f"ElementAddresses({self._kind!r}, {self._addresses!r})"


def _addresses(
    model: mujoco.MjModel,
    kind: str,
    obj: mujoco.mjtObj,
    count: int,
    address: np.ndarray | None = None,
) -> ElementAddresses:
    """Name -> ``address[id]`` (``None``: the id) of the ``count`` elements of type ``obj``."""
    resolved = {}
    for element_id in range(count):
        name = mujoco.mj_id2name(model, obj, element_id)
        if name:
            # Plain ints: the hot loops index memoryviews with them (numpy ints index slower).
            resolved[name] = int(element_id if address is None else address[element_id])
    return ElementAddresses(kind, resolved)


@dataclass(frozen=True, slots=True)
class ModelIndex:
    """Where each named element of a compiled model lives in MuJoCo's arrays.

    Built once per compiled model (``ModelIndex.from_model``); the walker and its controller
    copy the ints they need when they are built, so their 200 Hz loops index plain ints as
    with fixed indices, and an element added to the model moves the addresses without
    breaking them. Unnamed elements are left out.

    Attributes:
        qpos: joint name -> index into ``data.qpos`` (``model.jnt_qposadr``; one value per
            hinge or slide joint).
        qvel: joint name -> index into ``data.qvel`` (``model.jnt_dofadr``).
        sensor: sensor name -> index of its first value in ``data.sensordata``
            (``model.sensor_adr``); a 3-D sensor's x, y, z follow at +0, +1, +2.
        actuator: actuator name -> actuator id (index into ``data.ctrl`` and row of the
            ``model.actuator_*`` arrays).
        geom: geom name -> geom id (row of ``data.geom_xpos``, shape ``(ngeom, 3)``).
        body: body name -> body id (row of ``data.xpos``, shape ``(nbody, 3)``).
        site: site name -> site id (row of ``data.site_xpos``, shape ``(nsite, 3)``).
    """

    qpos: ElementAddresses
    qvel: ElementAddresses
    sensor: ElementAddresses
    actuator: ElementAddresses
    geom: ElementAddresses
    body: ElementAddresses
    site: ElementAddresses

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> ModelIndex:
        """Resolve the addresses of every named element of ``model``.

        Args:
            model: a compiled model (the walker's, or any other).

        Returns:
            The model's index.
        """
        obj = mujoco.mjtObj
        return cls(
            qpos=_addresses(model, "joint", obj.mjOBJ_JOINT, model.njnt, model.jnt_qposadr),
            qvel=_addresses(model, "joint", obj.mjOBJ_JOINT, model.njnt, model.jnt_dofadr),
            sensor=_addresses(model, "sensor", obj.mjOBJ_SENSOR, model.nsensor, model.sensor_adr),
            actuator=_addresses(model, "actuator", obj.mjOBJ_ACTUATOR, model.nu),
            geom=_addresses(model, "geom", obj.mjOBJ_GEOM, model.ngeom),
            body=_addresses(model, "body", obj.mjOBJ_BODY, model.nbody),
            site=_addresses(model, "site", obj.mjOBJ_SITE, model.nsite),
        )
