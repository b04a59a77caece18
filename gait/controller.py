"""The simulated user's gait: a SIMBICON-style state machine on impedance set-points.

After Yin, Loken & van de Panne (2007), "SIMBICON: simple biped locomotion
control", ACM Trans Graph 26(3):105, with three swing states:

* A (``swing_flex_s``): the swing thigh is driven forward and the swing knee flexes;
* B (``swing_extend_s``): the knee extends while the thigh is held forward; B lasts
  until the swing knee is below ``knee_extended_rad`` (a user waits for a slow
  prosthetic knee before loading it), at most ``extension_wait_s`` longer;
* C (until the swing foot touches down): the thigh retracts with the knee straight.

The stance hip holds the trunk's pitch (SIMBICON torso control: the stance-hip
torque is the trunk PD minus the swing-hip torque, which in joint space is an
impedance on the stance hip with a moving set-point). The swing hip tracks a
world-frame thigh angle with balance feedback
``theta_d = theta_d0 + c_d d + c_v (v - v_ref)``, where ``d`` is the horizontal COM
offset ahead of the stance ankle and ``v`` the COM velocity; this is how the user
regulates balance and speed when the prosthesis changes under it. The stance knee
yields to a flexed target just after heel strike (loading response), then holds
near extension; the stance ankle pushes off late in stance.

The user walks asymmetrically, as transfemoral amputees do: the prosthetic swing
has its own hip targets (``prosthetic_thigh_flex_rad`` for clearance,
``prosthetic_thigh_retract_rad`` for the terminal-swing retraction that extends the
passive knee before heel strike), the intact swing runs on its own clock
(``healthy_swing_time_scale``: the intact leg swings faster than the prosthesis), and
the trailing intact leg keeps pushing off for ``pushoff_hold_s`` into double support
(pre-swing) before it lifts.

The default parameters were found by CMA-ES (``gait/tuning.py``).
Parameters are stated for a reference body (1.75 m, 75 kg) and scaled by the
body (not tuned per subject): stiffnesses by ``M*H``, damping by ``M*H*sqrt(L/L0)``,
state durations by ``sqrt(L/L0)``, ``c_d`` by ``L0/L``, ``c_v`` by ``sqrt(L0/L)`` and
the speed reference by ``sqrt(L/L0)`` (Froude similarity; ``L`` is leg length).

The controller is called at 200 Hz with ``qpos``, ``qvel`` and ``sensordata`` as
sequences of Python floats (memoryviews of the model's arrays) and writes ``data.ctrl``
through a memoryview; it is the hot path, so it uses scalar arithmetic and no numpy, and
reads the model's elements at addresses resolved by name (``gait.model.ModelIndex``) when
it is built and when the legs change roles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from enum import Enum, IntEnum

import mujoco

from kneestudy.gait.body import BodyParameters
from kneestudy.gait.model import (
    COM_SENSOR,
    COM_VELOCITY_SENSOR,
    ROOT_PITCH_JOINT,
    ROOT_Z_JOINT,
    SIDES,
    ModelIndex,
    ankle_sensor_name,
    joint_name,
    touch_sensor_name,
)
from kneestudy.gait.prosthesis import PHASES, KneeImpedance, KneePhase

REFERENCE_HEIGHT_M = 1.75
REFERENCE_MASS_KG = 75.0
#: Leg length of the reference body (Winter fractions: 0.530 H), m.
REFERENCE_LEG_LENGTH_M = 0.530 * REFERENCE_HEIGHT_M
GRAVITY_M_S2 = 9.81

#: Foot contact threshold as a fraction of body weight.
CONTACT_THRESHOLD_BW = 0.05
#: Late stance (the knee's ste phase) starts when the loaded prosthetic ankle dorsiflexes past
#: this, rad: the Open Source Leg example controller's early-to-late-stance event (its
#: ``ANKLE_THETA_ESTANCE_TO_LSTANCE`` = 6 deg, opensourceleg 1.2.7 and later), the onset of
#: push-off (about 35-38 % of the cycle on the shipped gait). Mid-stance stays under the
#: early-stance impedance, so a late-stance equilibrium such as the published push-off ones
#: (Sup et al. 2009: 14-16 deg) flexes the knee into pre-swing, not through mid-stance.
STE_ONSET_DORSIFLEXION_RAD = math.radians(6.0)
#: Swing knee angle above which a velocity reversal counts as peak flexion, rad.
PEAK_FLEXION_MIN_RAD = math.radians(20.0)
#: Swing extension starts when the flexing knee slows below this rate, rad/s: at the
#: velocity reversal of an underdamped swing, or on the plateau of an overdamped one
#: (which never reverses by itself and would otherwise stay in swing flexion).
SWE_ONSET_RATE_RAD_S = 0.5
#: A fall: the pelvis this far below its standing height, in leg lengths ...
FALL_DROP_LEG_LENGTHS = 0.35
#: ... or the trunk pitched beyond these, rad (positive pitch leans the trunk forward, towards
#: the direction of walking).
FALL_PITCH_FORWARD_RAD = 1.0
FALL_PITCH_BACKWARD_RAD = 0.8


class SwingState(IntEnum):
    """The swing leg's states (SIMBICON's A, B, C), in the order it goes through them."""

    FLEX = 0  #: A: thigh and knee flex, for ``swing_flex_s``
    EXTEND = 1  #: B: the thigh holds and the knee extends
    RETRACT = 2  #: C: the thigh retracts until the swing heel strikes


class TickEvent(IntEnum):
    """What :meth:`GaitController.update` reports of a tick."""

    FELL = -1  #: the walker has fallen (pelvis too low or trunk pitched too far)
    NONE = 0
    STRIDE_END = 1  #: the prosthetic heel struck: a stride boundary


# The members as module names for the 200 Hz tick: a class attribute lookup on an Enum costs
# about 0.2 µs, a module name 0.04 µs, and a tick reads a dozen of them.
FLEX, EXTEND, RETRACT = SwingState
STF, STE, SWF, SWE = KneePhase
FELL, NO_EVENT, STRIDE_END = TickEvent


@dataclass(frozen=True, slots=True)
class GaitParameters:
    """Parameters of the healthy gait controller for the reference body (1.75 m, 75 kg).

    Angles in radians (flexion, dorsiflexion and forward lean positive), times in
    seconds, stiffness ``*_kp`` in N·m/rad and damping ``*_kd`` in N·m·s/rad for the
    reference body.

    ``healthy_preswing_hip_nm_per_kg`` caps the intact swing hip's torque, N·m per kg of body
    mass, from the prosthetic heel strike until the trailing intact foot unloads (pre-swing);
    ``inf`` caps nothing. It is the lever that lets the naive prosthetic knee yield: uncapped, in
    double support the swing-hip PD saturates and the prosthetic stance hip answers it on the
    trunk, pushing the prosthetic foot back, so the GRF passes in front of the knee and the naive
    knee stays on its stop through loading response. The shipped values come from the CMA-ES
    search with the cap free (``gait/tuning.py``; the candidate
    ``gait/tuning_candidates/cap_stage6_emphasis.txt``): the naive knee yields in loading
    response on every tuning body.
    """

    swing_flex_s: float = 0.3239
    swing_extend_s: float = 0.06913
    thigh_flex_rad: float = 0.7588
    thigh_extend_rad: float = 0.6438
    thigh_retract_rad: float = 0.2168
    knee_swing_flex_rad: float = 1.028
    knee_swing_extend_rad: float = 0.388
    knee_swing_retract_rad: float = 0.07065
    ankle_swing_rad: float = 0.1004
    knee_extended_rad: float = 0.5036
    extension_wait_s: float = 0.1576
    knee_load_rad: float = 0.6247
    load_s: float = 0.05699
    knee_stance_rad: float = 0.1256
    ankle_stance_rad: float = -0.07375
    ankle_pushoff_rad: float = -0.1512
    pushoff_start_s: float = 0.2896
    torso_lean_rad: float = 0.1431
    balance_cd: float = 0.254
    balance_cv: float = 0.1657
    speed_ref_m_s: float = 0.9301
    hip_swing_kp: float = 270.9
    hip_swing_kd: float = 39.76
    torso_kp: float = 435.4
    torso_kd: float = 37.67
    knee_swing_kp: float = 56.36
    knee_swing_kd: float = 7.049
    knee_load_kp: float = 233.8
    knee_stance_kp: float = 271.6
    knee_stance_kd: float = 34.62
    ankle_kp: float = 227
    ankle_kd: float = 16.4
    prosthetic_thigh_flex_rad: float = 0.8796
    prosthetic_thigh_retract_rad: float = 0.04784
    pushoff_hold_s: float = 0.05879
    healthy_swing_time_scale: float = 0.8498
    healthy_preswing_hip_nm_per_kg: float = 0.3811

    def with_values(self, **changes: float) -> GaitParameters:
        """A copy with some parameters changed."""
        return replace(self, **changes)

    @classmethod
    def names(cls) -> list[str]:
        """Parameter names in declaration order."""
        return [f.name for f in fields(cls)]


class GaitScale(Enum):
    """How a healthy-gait parameter scales from the reference body to another.

    With ``l`` the leg-length ratio, stiffness scales with mass × height (a torque for the same
    angle), times with ``√l`` and speeds with ``√l`` (both Froude), damping with stiffness ×
    time; the balance gains feed back a position and a velocity, so they scale as their
    inverse.
    """

    NONE = "none"  # angles, ratios, per-kg values
    STIFFNESS = "stiffness"  # × (m h) / (m0 h0)
    DAMPING = "damping"  # × stiffness ratio × √l
    TIME = "time"  # × √l
    SPEED = "speed"  # × √l
    PER_LENGTH = "per length"  # ÷ l
    PER_SPEED = "per speed"  # ÷ √l


#: The scaling of every :class:`GaitParameters` field, stated one by one (a test checks that
#: it covers every field and agrees with each name's unit).
GAIT_SCALING: dict[str, GaitScale] = {
    "swing_flex_s": GaitScale.TIME,
    "swing_extend_s": GaitScale.TIME,
    "thigh_flex_rad": GaitScale.NONE,
    "thigh_extend_rad": GaitScale.NONE,
    "thigh_retract_rad": GaitScale.NONE,
    "knee_swing_flex_rad": GaitScale.NONE,
    "knee_swing_extend_rad": GaitScale.NONE,
    "knee_swing_retract_rad": GaitScale.NONE,
    "ankle_swing_rad": GaitScale.NONE,
    "knee_extended_rad": GaitScale.NONE,
    "extension_wait_s": GaitScale.TIME,
    "knee_load_rad": GaitScale.NONE,
    "load_s": GaitScale.TIME,
    "knee_stance_rad": GaitScale.NONE,
    "ankle_stance_rad": GaitScale.NONE,
    "ankle_pushoff_rad": GaitScale.NONE,
    "pushoff_start_s": GaitScale.TIME,
    "torso_lean_rad": GaitScale.NONE,
    "balance_cd": GaitScale.PER_LENGTH,
    "balance_cv": GaitScale.PER_SPEED,
    "speed_ref_m_s": GaitScale.SPEED,
    "hip_swing_kp": GaitScale.STIFFNESS,
    "hip_swing_kd": GaitScale.DAMPING,
    "torso_kp": GaitScale.STIFFNESS,
    "torso_kd": GaitScale.DAMPING,
    "knee_swing_kp": GaitScale.STIFFNESS,
    "knee_swing_kd": GaitScale.DAMPING,
    "knee_load_kp": GaitScale.STIFFNESS,
    "knee_stance_kp": GaitScale.STIFFNESS,
    "knee_stance_kd": GaitScale.DAMPING,
    "ankle_kp": GaitScale.STIFFNESS,
    "ankle_kd": GaitScale.DAMPING,
    "prosthetic_thigh_flex_rad": GaitScale.NONE,
    "prosthetic_thigh_retract_rad": GaitScale.NONE,
    "pushoff_hold_s": GaitScale.TIME,
    "healthy_swing_time_scale": GaitScale.NONE,
    "healthy_preswing_hip_nm_per_kg": GaitScale.NONE,
}


@dataclass(frozen=True, slots=True)
class ScaledGait:
    """``GaitParameters`` scaled to one body (same fields, body units)."""

    params: GaitParameters

    @classmethod
    def for_body(cls, params: GaitParameters, body: BodyParameters) -> ScaledGait:
        """Scale the reference-body parameters to ``body`` (:data:`GAIT_SCALING`)."""
        stiffness = body.mass_kg * body.height_m / (REFERENCE_MASS_KG * REFERENCE_HEIGHT_M)
        length_ratio = body.leg_length_m / REFERENCE_LEG_LENGTH_M
        time = math.sqrt(length_ratio)
        factors = {
            GaitScale.STIFFNESS: stiffness,
            GaitScale.DAMPING: stiffness * time,
            GaitScale.TIME: time,
            GaitScale.SPEED: time,
        }
        divisors = {GaitScale.PER_LENGTH: length_ratio, GaitScale.PER_SPEED: time}
        changes: dict[str, float] = {}
        for name in GaitParameters.names():
            value, rule = getattr(params, name), GAIT_SCALING[name]
            if rule in factors:
                value *= factors[rule]
            elif rule in divisors:
                value /= divisors[rule]
            changes[name] = value
        return cls(replace(params, **changes))


class GaitController:
    """Healthy-gait state machine plus the prosthetic knee's phase machine.

    Holds the controller state (stance side, swing state timer, knee phase) and
    writes actuator set-points and, on events, impedance gains into the model.

    Args:
        model: the compiled walker (its actuator gains are written at events).
        data: the walker's ``MjData``.
        body: the subject's body parameters.
        gait: the healthy gait parameters, already scaled to the body.
        index: the model's element addresses (``None``: resolved from ``model``).

    Raises:
        KeyError: the model lacks one of the walker's named elements.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        body: BodyParameters,
        gait: ScaledGait,
        *,
        index: ModelIndex | None = None,
    ) -> None:
        self.model = model
        self.data = data
        self.body = body
        self.gait = gait.params
        self.prosthetic = body.prosthetic_side
        self.healthy = "left" if self.prosthetic == "right" else "right"
        index = ModelIndex.from_model(model) if index is None else index
        self.index = index
        qpos, qvel, sensor = index.qpos, index.qvel, index.sensor
        actuator = index.actuator
        self._act_hip = {side: actuator[joint_name(side, "hip")] for side in SIDES}
        self._act_healthy_knee = actuator[joint_name(self.healthy, "knee")]
        self._act_healthy_ankle = actuator[joint_name(self.healthy, "ankle")]
        self._act_prosthetic_knee = actuator[joint_name(self.prosthetic, "knee")]
        self._root_z_q = qpos[ROOT_Z_JOINT]
        self._root_pitch_q = qpos[ROOT_PITCH_JOINT]
        self._root_pitch_v = qvel[ROOT_PITCH_JOINT]
        # x is the first of the COM sensors' xyz.
        self._com_x = sensor[COM_SENSOR]
        self._com_vx = sensor[COM_VELOCITY_SENSOR]
        self._hip_q = {side: qpos[joint_name(side, "hip")] for side in SIDES}
        self._hip_v = {side: qvel[joint_name(side, "hip")] for side in SIDES}
        self._knee_q = {side: qpos[joint_name(side, "knee")] for side in SIDES}
        self._touch = {side: sensor[touch_sensor_name(side)] for side in SIDES}
        self._ankle_x = {side: sensor[ankle_sensor_name(side)] for side in SIDES}
        self._prosthetic_knee_q = self._knee_q[self.prosthetic]
        self._prosthetic_knee_v = qvel[joint_name(self.prosthetic, "knee")]
        self._prosthetic_ankle_q = qpos[joint_name(self.prosthetic, "ankle")]
        self._prosthetic_touch = self._touch[self.prosthetic]
        g = self.gait
        self._fall_z = -FALL_DROP_LEG_LENGTHS * body.leg_length_m
        self._swing_ab_s = g.swing_flex_s + g.swing_extend_s
        self._swing_wait_s = self._swing_ab_s + g.extension_wait_s
        self._swing_hip_kd_over_kp = g.hip_swing_kd / g.hip_swing_kp
        self._torso_kd_over_kp = g.torso_kd / g.torso_kp
        self.contact_threshold_n = CONTACT_THRESHOLD_BW * body.mass_kg * GRAVITY_M_S2
        self._preswing_limit_nm = g.healthy_preswing_hip_nm_per_kg * body.mass_kg
        # Writes go straight into data.ctrl (the buffer lives as long as data).
        self.ctrl = memoryview(data.ctrl)
        self.knee: dict[str, KneeImpedance] | None = None
        self._knee_setpoint_rad = 0.0
        # Per-step variability of the swing state durations (multiplier, set by the walker).
        self.duration_factor = 1.0
        self.speed_ref_m_s = self.gait.speed_ref_m_s
        # Times of the latest late-stance onset, prosthetic toe-off and swing-extension onset
        # (the walker keeps those inside the current stride).
        self.ste_onset_s = float("-inf")
        self.toe_off_s = float("-inf")
        self.swe_onset_s = float("-inf")
        self.knee_phase = STE
        self.reset_state(stance="left", time_s=0.0)

    # ----------------------------------------------------------------- state
    def reset_state(self, *, stance: str, time_s: float) -> None:
        """Start a step with ``stance`` as the stance leg at ``time_s``."""
        self.stance = stance
        self.swing = "right" if stance == "left" else "left"
        self.step_start_s = time_s
        if stance != self.prosthetic and self.knee_phase == STF:
            # The intact heel struck before the prosthetic ankle reached push-off: late
            # stance starts now (recorded, so the stride's phase windows stay whole).
            self.ste_onset_s = time_s
        self.knee_phase = STF if stance == self.prosthetic else STE
        self.swing_state = FLEX
        self._loaded = False
        # The trailing intact foot is still loaded (pre-swing) until it first unloads; with no
        # cap (the shipped walker) there is nothing to watch.
        self._preswing = self.swing != self.prosthetic and math.isfinite(self._preswing_limit_nm)
        self._set_roles()
        self._set_role_gains()

    def _set_roles(self) -> None:
        """Addresses and flags of the current stance and swing legs' roles."""
        g = self.gait
        stance = self.stance
        # Addresses of this step's roles, so the 200 Hz update does no name look-ups.
        self._sw_hip_q = self._hip_q[self.swing]
        self._sw_hip_v = self._hip_v[self.swing]
        self._sw_knee_q = self._knee_q[self.swing]
        self._st_hip_q = self._hip_q[stance]
        self._st_hip_v = self._hip_v[stance]
        self._touch_swing = self._touch[self.swing]
        self._ankle_stance = self._ankle_x[stance]
        self._act_swing_hip = self._act_hip[self.swing]
        self._act_stance_hip = self._act_hip[stance]
        self._swing_is_prosthetic = self.swing == self.prosthetic
        # The intact leg swings faster than the prosthesis (its own time scale).
        self._swing_clock = 1.0 if self._swing_is_prosthetic else 1.0 / g.healthy_swing_time_scale
        self._healthy_in_stance = stance == self.healthy

    def set_knee(self, knee: dict[str, KneeImpedance]) -> None:
        """Impedance of each prosthetic-knee phase for the coming stride."""
        self.knee = knee
        self._write_knee_gains()

    def _set_gains(self, i: int, kp: float, kd: float) -> None:
        """Write stiffness ``kp`` and damping ``kd`` into actuator ``i``."""
        self.model.actuator_gainprm[i, 0] = kp
        self.model.actuator_biasprm[i, 1] = -kp
        self.model.actuator_biasprm[i, 2] = -kd

    def _set_role_gains(self) -> None:
        g = self.gait
        self._set_gains(self._act_stance_hip, g.torso_kp, g.torso_kd)
        self._set_gains(self._act_swing_hip, g.hip_swing_kp, g.hip_swing_kd)
        if self._healthy_in_stance:
            self._set_gains(self._act_healthy_knee, g.knee_load_kp, g.knee_stance_kd)
        else:
            self._set_gains(self._act_healthy_knee, g.knee_swing_kp, g.knee_swing_kd)
        self._set_gains(self._act_healthy_ankle, g.ankle_kp, g.ankle_kd)

    def _write_knee_gains(self) -> None:
        if self.knee is None:
            return
        imp = self.knee[PHASES[self.knee_phase]]
        self._set_gains(
            self._act_prosthetic_knee, imp.stiffness_nm_per_rad, imp.damping_nms_per_rad
        )
        self._knee_setpoint_rad = math.radians(imp.equilibrium_deg)

    # ---------------------------------------------------------------- update
    def update(
        self, time_s: float, qpos: list[float], qvel: list[float], sensor: list[float]
    ) -> TickEvent:
        """One 200 Hz controller tick.

        Args:
            time_s: simulation time.
            qpos, qvel, sensordata: the model's arrays (sequences of floats).

        Returns:
            ``TickEvent.STRIDE_END`` if the prosthetic foot struck the ground this tick (a
            stride boundary), ``TickEvent.FELL`` if the walker has fallen, else ``NONE``.
        """
        g = self.gait
        pitch = qpos[self._root_pitch_q]
        pitch_rate = qvel[self._root_pitch_v]
        if (
            qpos[self._root_z_q] < self._fall_z
            or pitch > FALL_PITCH_FORWARD_RAD
            or pitch < -FALL_PITCH_BACKWARD_RAD
            or pitch != pitch
        ):
            return FELL  # (pitch != pitch: NaN)
        t = (time_s - self.step_start_s) / self.duration_factor
        event = NO_EVENT

        # Swing states: A -> B on time; B -> C on time once the swing knee has extended
        # (a user waits for a slow prosthetic knee before loading it, up to a limit).
        swing_state = self.swing_state
        t_swing = t * self._swing_clock
        if swing_state == FLEX and t_swing >= g.swing_flex_s:
            swing_state = EXTEND
        if (
            swing_state == EXTEND
            and t_swing >= self._swing_ab_s
            and (qpos[self._sw_knee_q] < g.knee_extended_rad or t_swing >= self._swing_wait_s)
        ):
            swing_state = RETRACT
        self.swing_state = swing_state
        # Heel strike of the swing foot in state C ends the step.
        if swing_state == RETRACT and sensor[self._touch_swing] > self.contact_threshold_n:
            event = STRIDE_END if self._swing_is_prosthetic else NO_EVENT
            self.reset_state(stance=self.swing, time_s=time_s)
            if self.knee is not None:
                self._write_knee_gains()
            swing_state = FLEX
            t = 0.0

        ctrl = self.ctrl
        com_x = sensor[self._com_x]
        balance = g.balance_cd * (com_x - sensor[self._ankle_stance]) + g.balance_cv * (
            sensor[self._com_vx] - self.speed_ref_m_s
        )
        if swing_state == FLEX:
            thigh_target = (
                g.prosthetic_thigh_flex_rad if self._swing_is_prosthetic else g.thigh_flex_rad
            )
            knee_target = g.knee_swing_flex_rad
        elif swing_state == EXTEND:
            thigh_target, knee_target = g.thigh_extend_rad, g.knee_swing_extend_rad
        else:
            thigh_target = (
                g.prosthetic_thigh_retract_rad if self._swing_is_prosthetic else g.thigh_retract_rad
            )
            knee_target = g.knee_swing_retract_rad

        # Swing hip: world-frame thigh angle (thigh = hip - pitch) as a joint set-point.
        swing_hip_setpoint = thigh_target + balance + pitch
        swing_hip_torque = g.hip_swing_kp * (swing_hip_setpoint - qpos[self._sw_hip_q]) + (
            g.hip_swing_kd * (pitch_rate - qvel[self._sw_hip_v])
        )
        ctrl[self._act_swing_hip] = swing_hip_setpoint + self._swing_hip_kd_over_kp * pitch_rate
        if self._preswing:
            if swing_state != FLEX or sensor[self._touch_swing] < self.contact_threshold_n:
                self._preswing = False
            elif abs(swing_hip_torque) > self._preswing_limit_nm:
                # The capped torque, written as the servo's set-point: kp (u - q) - kd qdot.
                swing_hip_torque = math.copysign(self._preswing_limit_nm, swing_hip_torque)
                ctrl[self._act_swing_hip] = (
                    qpos[self._sw_hip_q]
                    + (swing_hip_torque + g.hip_swing_kd * qvel[self._sw_hip_v]) / g.hip_swing_kp
                )
        # Stance hip: trunk PD minus the swing hip's torque, as an impedance on the joint.
        stance_setpoint = (
            qpos[self._st_hip_q] - pitch + g.torso_lean_rad - swing_hip_torque / g.torso_kp
        )
        ctrl[self._act_stance_hip] = stance_setpoint + self._torso_kd_over_kp * (
            qvel[self._st_hip_v] - pitch_rate
        )

        # Healthy knee and ankle.
        if self._healthy_in_stance:
            if t < g.load_s:
                ctrl[self._act_healthy_knee] = g.knee_load_rad
            else:
                if not self._loaded:
                    self._loaded = True
                    self._set_gains(self._act_healthy_knee, g.knee_stance_kp, g.knee_stance_kd)
                ctrl[self._act_healthy_knee] = g.knee_stance_rad
            ctrl[self._act_healthy_ankle] = (
                g.ankle_pushoff_rad if t > g.pushoff_start_s else g.ankle_stance_rad
            )
        elif t < g.pushoff_hold_s:
            # Pre-swing: the trailing intact leg keeps pushing off into double support.
            ctrl[self._act_healthy_knee] = g.knee_stance_rad
            ctrl[self._act_healthy_ankle] = g.ankle_pushoff_rad
        else:
            ctrl[self._act_healthy_knee] = knee_target
            ctrl[self._act_healthy_ankle] = g.ankle_swing_rad

        # Prosthetic knee phases.
        if self.knee is not None:
            self._update_knee_phase(time_s, qpos, qvel, sensor)
            ctrl[self._act_prosthetic_knee] = self._knee_setpoint_rad
        return event

    def _update_knee_phase(
        self,
        time_s: float,
        qpos: list[float],
        qvel: list[float],
        sensor: list[float],
    ) -> None:
        phase = self.knee_phase
        # stf -> ste when the loaded prosthetic ankle dorsiflexes past push-off onset;
        # ste -> swf at toe-off (prosthetic leg in swing and unloaded);
        # swf -> swe at peak flexion (above 20 degrees the knee stops flexing).
        if phase == STF:
            if (
                qpos[self._prosthetic_ankle_q] <= STE_ONSET_DORSIFLEXION_RAD
                or sensor[self._prosthetic_touch] < self.contact_threshold_n
            ):
                return
            self.knee_phase = STE
            self.ste_onset_s = time_s
        elif phase == STE:
            if not (
                self._swing_is_prosthetic
                and sensor[self._prosthetic_touch] < self.contact_threshold_n
            ):
                return
            self.knee_phase = SWF
            self.toe_off_s = time_s
        elif phase == SWF:
            if not (
                qpos[self._prosthetic_knee_q] > PEAK_FLEXION_MIN_RAD
                and qvel[self._prosthetic_knee_v] < SWE_ONSET_RATE_RAD_S
            ):
                return
            self.knee_phase = SWE
            self.swe_onset_s = time_s
        else:
            return
        self._write_knee_gains()
