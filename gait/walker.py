"""Stride-level walking API: ``Walker(subject, seed=...).step_stride(knee) -> StrideRecord``.

A stride runs from one heel strike of the prosthetic foot to the next. The
simulation advances ``mj_step(model, data, nstep=n)`` between 200 Hz controller
ticks, with ``n = 5 ms / timestep`` (5 steps of the model's default 1 ms timestep);
the impedance laws run inside MuJoCo.

Gait noise comes from the subject, the day and the walker's seed:

* stride-to-stride variability: the swing-state durations of each stride are
  multiplied by a factor drawn from N(1, sd), with sd calibrated so the stride-time
  coefficient of variation matches ``subject.stride_time_cv``;
* day-to-day variability: the speed reference of day ``day`` is offset by a draw
  from N(0, ``subject.speed_day_sd_m_s``) that follows the subject and the day, not the
  seed (:mod:`gait.days`), so every walker of a subject walks the same day;
* measurement noise: N(0, ``subject.knee_noise_sd_deg``) on every recorded knee
  sample (the simulation itself sees the true angle).

Walking speed follows the controller's Froude-scaled speed reference (plus the
day offset); ``subject.preferred_speed_m_s`` is not imposed on the walker, so a
subject's speed is an outcome of its body and its prosthesis, recorded per stride.

A fall (HAT too low or pitched too far), a stalled stride or a diverging
simulation ends the stride with ``fell=True`` (and ``diverged`` for the latter)
and the walker restarts from the steady walking state saved after warm-up.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from kneestudy.gait import stride_loop
from kneestudy.gait.body import BodyParameters, body_parameters
from kneestudy.gait.controller import (
    GRAVITY_M_S2,
    REFERENCE_LEG_LENGTH_M,
    GaitController,
    GaitParameters,
    ScaledGait,
    TickEvent,
)
from kneestudy.gait.cycle import CYCLE_POINTS
from kneestudy.gait.days import day_speed_z
from kneestudy.gait.model import (
    FOOT_SPHERES,
    ROOT_X_JOINT,
    ROOT_Z_JOINT,
    TIMESTEP_S,
    ModelIndex,
    build_model,
    build_spec,
    foot_sphere_name,
    joint_name,
    touch_sensor_name,
)
from kneestudy.gait.perturbation import Perturbation
from kneestudy.gait.prosthesis import PHASES, KneeImpedance, naive_knee_for_mass
from kneestudy.gait.stride_loop import CompiledStride

CONTROL_RATE_HZ = 200
#: Controller period, s.
CONTROL_TICK_S = 1.0 / CONTROL_RATE_HZ
#: How far ``steps * timestep`` may miss the controller period, s.
TICK_TOLERANCE_S = 1e-9
#: Strides walked (and discarded) before the steady state is saved.
WARMUP_STRIDES = 6
#: A stride longer than this (seconds, reference body) counts as a stall.
MAX_STRIDE_S = 2.5
#: Ratio of the per-stride duration-factor SD to the stride-time CV it produces
#: (measured on the default subject: 2.7 x 0.03 gives a stride-time CV of 0.029-0.030; the
#: contact-terminated swing dilutes the timing noise).
DURATION_NOISE_PER_CV = 2.7
#: The per-stride factor is a normal truncated at this many SDs: a swing cut short by
#: a 3-SD draw of a high-variability subject (30%) trips any user.
DURATION_NOISE_CLIP_SD = 2.0
#: Moving-average window for GRF peaks, s.
GRF_SMOOTHING_S = 0.020
#: Standing starts tried before a subject is declared unable to walk.
WARMUP_ATTEMPTS = 3
#: Margins cut from each end of the prosthetic swing (toe-off to heel strike) before toe
#: clearance and swing GRF are read, % of the cycle: they keep the foot's own lift-off and
#: landing out of the window.
SWING_MARGIN_PCT = 5.0
#: Values recorded each controller tick (see ``Walker._make_record``).
SAMPLE_COLUMNS = 8
#: MuJoCo's warnings of a numerically unstable state (bad qpos, qvel or qacc). Each one resets
#: the data (its time back to 0) and counts itself in ``data.warning``, which a stride clears at
#: its start, so a nonzero count at its end means the simulation diverged during the stride.
INSTABILITY_WARNINGS: tuple[int, ...] = (
    int(mujoco.mjtWarning.mjWARN_BADQPOS),
    int(mujoco.mjtWarning.mjWARN_BADQVEL),
    int(mujoco.mjtWarning.mjWARN_BADQACC),
)


def steps_per_tick(timestep_s: float) -> int:
    """Physics steps per 200 Hz controller tick for a physics timestep.

    Args:
        timestep_s: physics timestep, s.

    Returns:
        ``round(CONTROL_TICK_S / timestep_s)``, at least 1.

    Raises:
        ValueError: ``timestep_s`` is not positive, or does not divide the 5 ms controller
            period into a whole number of steps (within ``TICK_TOLERANCE_S``).
    """
    expected = (
        f"expected a timestep > 0 s that divides the {1000 * CONTROL_TICK_S:g} ms controller "
        "period into a whole number of steps (e.g. 0.001 or 0.0005)"
    )
    if not (math.isfinite(timestep_s) and timestep_s > 0):
        raise ValueError(f"timestep_s = {timestep_s!r}: {expected}")
    steps = round(CONTROL_TICK_S / timestep_s)
    if steps < 1 or abs(steps * timestep_s - CONTROL_TICK_S) > TICK_TOLERANCE_S:
        raise ValueError(f"timestep_s = {timestep_s!r}: {expected}")
    return steps


class WalkerError(RuntimeError):
    """The walker cannot walk this subject at all (it falls during every warm-up).

    Attributes:
        walked_s: simulated time the longest attempt lasted before it fell, s.
    """

    def __init__(self, message: str, walked_s: float) -> None:
        super().__init__(message)
        self.walked_s = walked_s


def _nan_curve() -> np.ndarray:
    """A cycle curve with no data, shape ``(101,)``."""
    return np.full(CYCLE_POINTS, np.nan)


@dataclass(frozen=True, slots=True)
class StrideRecord:
    """One stride, prosthetic heel strike to prosthetic heel strike.

    Curves are time-normalised to the gait cycle, shape ``(101,)`` over 0-100%.

    Attributes:
        duration_s: stride time.
        prosthetic_knee_deg, healthy_knee_deg: knee flexion (with measurement noise).
        prosthetic_hip_deg, healthy_hip_deg: hip flexion.
        grf_prosthetic_bw, grf_healthy_bw: vertical GRF per foot, body weights.
        grf_peak_bw: larger per-foot peak of the 20 ms moving-average vertical GRF.
        prosthetic_knee_200hz_deg: the prosthetic knee as sampled at 200 Hz, shape (n,).
        toe_off_pct: prosthetic toe-off, % of the cycle (NaN if not detected).
        swe_onset_pct: start of swing extension, % of the cycle (NaN if not detected).
        ste_onset_pct: start of late stance (the knee's ste phase), % of the cycle (NaN if
            not detected).
        speed_m_s: mean forward speed over the stride.
        knee: the impedance used in each phase.
        fell: the stride ended in a fall, stall or divergence (the walker restarted).
        diverged: the simulation went numerically unstable.
        index: stride number since the walker was created (0-based).
        heel_strike_healthy_knee_deg: healthy knee angle at its own heel strike
            (without measurement noise).
        healthy_heel_strike_pct: healthy heel strike, % of the prosthetic cycle.
        grf_prosthetic_smooth_bw, grf_healthy_smooth_bw: vertical GRF per foot as the
            20 ms moving average (the one ``grf_peak_bw`` is taken from), body weights,
            shape ``(101,)``; GRF peak features are read from these.
        min_toe_clearance_mm: lowest point of the prosthetic foot's contact spheres
            (sphere centre height minus radius) above the floor, minimum over the
            prosthetic swing window, mm; negative if a sphere sinks into the floor. The
            window runs from toe-off + ``SWING_MARGIN_PCT`` to heel strike -
            ``SWING_MARGIN_PCT`` (% of the cycle); NaN if toe-off was not detected or
            the window is empty.
        swing_grf_max_bw: largest vertical GRF of the prosthetic foot in the same
            window, body weights, from the raw 200 Hz touch samples (not smoothed);
            NaN as ``min_toe_clearance_mm``.
    """

    duration_s: float
    prosthetic_knee_deg: np.ndarray
    healthy_knee_deg: np.ndarray
    prosthetic_hip_deg: np.ndarray
    healthy_hip_deg: np.ndarray
    grf_prosthetic_bw: np.ndarray
    grf_healthy_bw: np.ndarray
    grf_peak_bw: float
    prosthetic_knee_200hz_deg: np.ndarray
    toe_off_pct: float
    swe_onset_pct: float
    speed_m_s: float
    knee: Mapping[str, KneeImpedance]
    fell: bool
    diverged: bool = False
    index: int = 0
    heel_strike_healthy_knee_deg: float = field(default=float("nan"))
    healthy_heel_strike_pct: float = field(default=float("nan"))
    grf_prosthetic_smooth_bw: np.ndarray = field(default_factory=_nan_curve)
    grf_healthy_smooth_bw: np.ndarray = field(default_factory=_nan_curve)
    min_toe_clearance_mm: float = field(default=float("nan"))
    swing_grf_max_bw: float = field(default=float("nan"))
    ste_onset_pct: float = field(default=float("nan"))


def _normalise(samples: np.ndarray) -> np.ndarray:
    """Resample ``(n,)`` or ``(n, k)`` samples onto 101 points of the cycle."""
    n = samples.shape[0]
    if n < 2:
        return np.full((CYCLE_POINTS, *samples.shape[1:]), np.nan)
    source = np.linspace(0.0, 1.0, n)
    target = np.linspace(0.0, 1.0, CYCLE_POINTS)
    if samples.ndim == 1:
        return np.interp(target, source, samples)
    return np.stack([np.interp(target, source, col) for col in samples.T], axis=1)


def _moving_average(samples: np.ndarray, window: int) -> np.ndarray:
    """Centred ``window``-sample moving average of ``(n, k)`` samples, same shape.

    The ends are padded with the end values, so the output keeps the input's length
    and time base (an even window is centred half a sample late).
    """
    before = (window - 1) // 2
    padded = np.concatenate(
        [samples[:1]] * before + [samples] + [samples[-1:]] * (window - 1 - before)
    )
    n = len(samples)
    total = padded[:n].copy()
    for shift in range(1, window):
        total += padded[shift : shift + n]
    return total / window


def _day_sd(subject: Any) -> float:
    return float(getattr(subject, "speed_day_sd_m_s", 0.0))


def naive_knee(subject: Any) -> dict[str, KneeImpedance]:
    """The naive controller of ``subject``: OSL defaults normalised by body mass."""
    body = subject if isinstance(subject, BodyParameters) else body_parameters(subject)
    return naive_knee_for_mass(body.mass_kg)


class Walker:
    """A subject walking in MuJoCo, one stride at a time.

    Args:
        subject: a ``cohort.Subject``.
        seed: seed of every noise draw of this walker.
        day: session day (an integer >= 0); with the subject it sets the day's speed offset
            (:mod:`gait.days`: the same for every walker of this subject and day, whatever
            its seed).
        gait: healthy-gait parameters for the reference body (default: tuned).
        warmup_strides: strides walked before the steady state is saved.
        timestep_s: physics timestep, s (``None``: the model's, ``gait.model.TIMESTEP_S``);
            the controller stays at 200 Hz, so it must divide 5 ms into whole steps.
        perturbation: one parameter group of the walker scaled for a sensitivity analysis
            (:mod:`gait.perturbation`); ``None``: the nominal walker. The seed's noise draws
            are the same either way.
        compiled: walk each stride with the compiled loop (``gait/_stride.c``, bit-identical
            to the Python one; :mod:`gait.stride_loop`): True requires it, False walks in
            Python, None (default) follows ``KNEESTUDY_STRIDE_LOOP`` (``auto``: compiled when
            it is built for this MuJoCo, else Python with a one-line notice).

    Attributes:
        model, data: the subject's compiled walker and its state.
        stride_loop: ``"compiled"`` or ``"python"``, the loop this walker walks with.
        index: the model's element addresses, resolved by name once (shared with the
            controller).

    Raises:
        ValueError: ``timestep_s`` is not a positive divisor of the 5 ms controller period, or
            ``day`` is not an integer >= 0.
        WalkerError: every warm-up attempt fell.
    """

    def __init__(
        self,
        subject: Any,
        *,
        seed: int,
        day: int = 0,
        gait: GaitParameters | None = None,
        warmup_strides: int = WARMUP_STRIDES,
        timestep_s: float | None = None,
        perturbation: Perturbation | None = None,
        compiled: bool | None = None,
    ) -> None:
        # Checked before the model is built: a bad timestep fails at once.
        self.steps_per_tick = steps_per_tick(TIMESTEP_S if timestep_s is None else timestep_s)
        self.perturbation = perturbation
        if isinstance(day, bool) or not isinstance(day, int | np.integer) or day < 0:
            raise ValueError(f"day must be an integer >= 0, got {day!r}")
        # The day's draw belongs to the subject as enrolled: a perturbed copy walks its day.
        day_z = day_speed_z(subject, day) if _day_sd(subject) else 0.0
        if perturbation is not None:
            subject = perturbation.subject(subject)
            gait = perturbation.gait(gait or GaitParameters())
        self.subject = subject
        self.body = body_parameters(subject)
        if perturbation is None:
            self.model = build_model(self.body)
        else:
            self.body = perturbation.body(self.body)
            spec = build_spec(self.body)
            perturbation.spec(spec)
            self.model = spec.compile()
        self.index = ModelIndex.from_model(self.model)
        if timestep_s is not None:
            self.model.opt.timestep = timestep_s
        self.data = mujoco.MjData(self.model)
        self.seed = int(seed)
        self.day = int(day)
        scaled = ScaledGait.for_body(gait or GaitParameters(), self.body)
        self.controller = GaitController(self.model, self.data, self.body, scaled, index=self.index)
        self.naive = naive_knee(self.body)
        self._rng = np.random.default_rng(
            np.random.SeedSequence(self.seed, spawn_key=(1, self.day))
        )
        self.day_speed_offset_m_s = _day_sd(subject) * day_z
        self.speed_ref_m_s = scaled.params.speed_ref_m_s + self.day_speed_offset_m_s
        self.controller.speed_ref_m_s = self.speed_ref_m_s
        self._duration_sd = DURATION_NOISE_PER_CV * float(getattr(subject, "stride_time_cv", 0.0))
        self._knee_noise_sd_deg = float(getattr(subject, "knee_noise_sd_deg", 0.0))
        self._weight_n = self.body.mass_kg * GRAVITY_M_S2
        self._max_stride_s = MAX_STRIDE_S * math.sqrt(
            self.body.leg_length_m / REFERENCE_LEG_LENGTH_M
        )
        qpos, sensor = self.index.qpos, self.index.sensor
        prosthetic, healthy = self.body.prosthetic_side, self.controller.healthy
        self._root_x_q = qpos[ROOT_X_JOINT]
        self._root_x_v = self.index.qvel[ROOT_X_JOINT]
        self._root_z_q = qpos[ROOT_Z_JOINT]
        self._prosthetic_knee = qpos[joint_name(prosthetic, "knee")]
        self._healthy_knee = qpos[joint_name(healthy, "knee")]
        self._prosthetic_hip = qpos[joint_name(prosthetic, "hip")]
        self._healthy_hip = qpos[joint_name(healthy, "hip")]
        self._touch_prosthetic = sensor[touch_sensor_name(prosthetic)]
        self._touch_healthy = sensor[touch_sensor_name(healthy)]
        sphere_ids = [self.index.geom[foot_sphere_name(name, prosthetic)] for name in FOOT_SPHERES]
        # Offsets of the spheres' z in the flattened ``geom_xpos`` (ngeom x 3).
        self._sphere_z = [3 * i + 2 for i in sphere_ids]
        self._sphere_radius_m = np.array([self.model.geom_size[i, 0] for i in sphere_ids])
        self._compiled: CompiledStride | None = None
        if stride_loop.usable(compiled):
            tick_s = self.model.opt.timestep * self.steps_per_tick
            self._compiled = CompiledStride(
                self.controller,
                sample_q=(
                    self._prosthetic_knee,
                    self._healthy_knee,
                    self._prosthetic_hip,
                    self._healthy_hip,
                ),
                sample_touch=(self._touch_prosthetic, self._touch_healthy),
                sample_z=(self._sphere_z[0], self._sphere_z[1]),
                max_ticks=math.ceil(self._max_stride_s / tick_s) + 4,
                nstep=self.steps_per_tick,
            )
        self.stride_loop = "python" if self._compiled is None else "compiled"
        self.n_strides = 0
        self.n_falls = 0
        self._steady_state: np.ndarray | None = None
        walked_s = 0.0
        for _attempt in range(WARMUP_ATTEMPTS):
            falls_before = self.n_falls
            self._start_walking()
            for _ in range(warmup_strides):
                if self.n_falls > falls_before:
                    break
                self._walk_one(self.naive, record=False)
            walked_s = max(walked_s, self.data.time)
            if self.n_falls == falls_before:
                break
        else:
            raise WalkerError(
                f"subject {getattr(subject, 'subject_id', '?')} could not start walking "
                f"({WARMUP_ATTEMPTS} attempts fell during warm-up)",
                walked_s,
            )
        self.n_falls = 0
        self._steady_state = self._save_state()
        self._steady_rng_state = self._rng.bit_generator.state
        self.n_restarts = 0

    # ------------------------------------------------------------ state
    def _start_walking(self) -> None:
        """Put the walker mid-step on its healthy leg with forward speed, until it walks."""
        d = self.data
        mujoco.mj_resetData(self.model, d)
        healthy = self.controller.healthy
        split_rad = 0.25
        d.qpos[self._healthy_hip] = split_rad
        d.qpos[self._prosthetic_hip] = -split_rad
        d.qpos[self._root_z_q] = -self.body.leg_length_m * (1.0 - math.cos(split_rad))
        d.qvel[self._root_x_v] = self.speed_ref_m_s
        mujoco.mj_forward(self.model, d)
        self.controller.set_knee(self.naive)
        self.controller.reset_state(stance=healthy, time_s=d.time)
        # Walk to the first prosthetic heel strike.
        self._walk_one(self.naive, record=False)

    def _save_state(self) -> np.ndarray:
        size = mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_INTEGRATION)
        state = np.empty(size)
        mujoco.mj_getState(self.model, self.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        return state

    def _restore_steady_state(self) -> None:
        mujoco.mj_setState(
            self.model, self.data, self._steady_state, mujoco.mjtState.mjSTATE_INTEGRATION
        )
        mujoco.mj_forward(self.model, self.data)
        self.controller.reset_state(stance=self.body.prosthetic_side, time_s=self.data.time)

    def restart(self, *, seed: int | None = None) -> None:
        """Go back to the steady walking state saved after warm-up, without walking again.

        The body, the controller and the stride noise return to where they were when the steady
        state was saved, so every ``restart()`` is followed by the same strides for the same
        impedances (common random numbers, at the cost of no warm-up): the strides the walker
        walked first after it was built (measured bit-identical on the default subject, noise
        included, seed 0, 10 strides).

        Args:
            seed: ``None`` replays the saved noise stream; an integer gives the stride-to-stride
                and measurement noise a fresh stream of that seed (as ``Walker(seed=seed)``
                would draw it for this day). The day's speed offset and the saved state stay this
                walker's.

        Counters (``n_strides``, ``n_falls``) keep running; ``n_restarts`` counts the calls.
        """
        if seed is None:
            self._rng.bit_generator.state = self._steady_rng_state
        else:
            self._rng = np.random.default_rng(
                np.random.SeedSequence(int(seed), spawn_key=(1, self.day))
            )
        self._restore_steady_state()
        self.n_restarts += 1

    # ------------------------------------------------------------ walking
    def _resolve_knee(
        self, knee: Mapping[str, KneeImpedance | None] | None
    ) -> dict[str, KneeImpedance]:
        if knee is None:
            return dict(self.naive)
        unknown = set(knee) - set(PHASES)
        if unknown:
            raise ValueError(f"unknown knee phase(s) {sorted(unknown)}; expected {list(PHASES)}")
        return {p: (knee.get(p) or self.naive[p]) for p in PHASES}

    def step_stride(self, knee: Mapping[str, KneeImpedance | None] | None = None) -> StrideRecord:
        """Walk one stride with the given phase impedances (missing or ``None``: naive).

        Returns:
            The stride's record. After a fall the walker has already restarted.
        """
        return self._walk_one(self._resolve_knee(knee), record=True)

    def walk(
        self, n_strides: int, knee: Mapping[str, KneeImpedance | None] | None = None
    ) -> list[StrideRecord]:
        """Walk ``n_strides`` strides with the same impedances."""
        resolved = self._resolve_knee(knee)
        return [self._walk_one(resolved, record=True) for _ in range(n_strides)]

    def _walk_one(
        self,
        knee: dict[str, KneeImpedance],
        *,
        record: bool,
    ) -> StrideRecord | None:
        m, d, ctl = self.model, self.data, self.controller
        z = float(self._rng.standard_normal())
        ctl.duration_factor = 1.0 + self._duration_sd * max(
            -DURATION_NOISE_CLIP_SD, min(DURATION_NOISE_CLIP_SD, z)
        )
        ctl.set_knee(knee)
        start_time = d.time
        warnings = d.warning
        for warning in INSTABILITY_WARNINGS:
            warnings[warning].number = 0
        root_x = self._root_x_q
        start_x = float(d.qpos[root_x])
        deadline = start_time + self._max_stride_s
        loop = self._python_loop if self._compiled is None else self._compiled.walk
        table, fell, healthy_hs_knee, healthy_hs_s = loop(
            m, d, start_time=start_time, deadline=deadline
        )
        diverged = fell and any(warnings[warning].number for warning in INSTABILITY_WARNINGS)
        duration_s = d.time - start_time if not diverged else float("nan")
        speed = (float(d.qpos[root_x]) - start_x) / duration_s if duration_s > 0 else float("nan")
        ste_s, toe_off_s, swe_s = ctl.ste_onset_s, ctl.toe_off_s, ctl.swe_onset_s
        if fell:
            self.n_falls += 1
            if self._steady_state is not None:
                self._restore_steady_state()
        if not record:
            return None
        index = self.n_strides
        self.n_strides += 1
        return self._make_record(
            table,
            duration_s=duration_s,
            start_time=start_time,
            ste_s=ste_s,
            toe_off_s=toe_off_s,
            swe_s=swe_s,
            speed=speed,
            knee=knee,
            fell=fell,
            diverged=diverged,
            index=index,
            healthy_hs_knee_rad=healthy_hs_knee,
            healthy_hs_s=healthy_hs_s,
        )

    def _python_loop(
        self, m: mujoco.MjModel, d: mujoco.MjData, *, start_time: float, deadline: float
    ) -> tuple[np.ndarray, bool, float, float]:
        """The stride loop in Python (the reference of ``gait/_stride.c``, same signature as
        :meth:`gait.stride_loop.CompiledStride.walk`): tick until the prosthetic heel strikes or
        the walker falls.

        Returns:
            The samples ``(ticks, SAMPLE_COLUMNS)``; whether it fell (a fall, a stall past
            ``deadline``, or MuJoCo's reset of a diverged state); the healthy knee angle (rad) and
            time (s) of the last healthy heel strike (NaN and -inf if none).
        """
        ctl = self.controller
        pk, hk, ph, hh = (
            self._prosthetic_knee,
            self._healthy_knee,
            self._prosthetic_hip,
            self._healthy_hip,
        )
        tp, th = self._touch_prosthetic, self._touch_healthy
        heel_z, toe_z = self._sphere_z
        # A memoryview of the flattened geom_xpos reads a Python float in one index.
        geom_xpos = memoryview(d.geom_xpos.reshape(-1))
        # Memoryviews read the live arrays as Python floats without copying them each tick.
        qpos, qvel, sensor = memoryview(d.qpos), memoryview(d.qvel), memoryview(d.sensordata)
        # One flat list (8 values a tick) is cheaper to fill and to convert than rows.
        samples: list[float] = []
        extend = samples.extend
        step = mujoco.mj_step
        nstep = self.steps_per_tick
        update = ctl.update
        fell = False
        healthy_hs_knee = float("nan")
        healthy_hs_s = float("-inf")
        previous_stance = ctl.stance
        stride_end, fall = TickEvent.STRIDE_END, TickEvent.FELL
        while True:
            step(m, d, nstep=nstep)
            time_s = d.time
            extend(
                (
                    qpos[pk],
                    qpos[hk],
                    qpos[ph],
                    qpos[hh],
                    sensor[tp],
                    sensor[th],
                    geom_xpos[heel_z],
                    geom_xpos[toe_z],
                )
            )
            event = update(time_s, qpos, qvel, sensor)
            if event == stride_end:
                break
            # MuJoCo's reset of an unstable state sends time back: the cheap test per tick.
            if event == fall or time_s > deadline or time_s < start_time:
                fell = True
                break
            if ctl.stance != previous_stance:
                healthy_hs_knee = qpos[hk]
                healthy_hs_s = time_s
                previous_stance = ctl.stance
        table = np.fromiter(samples, float, len(samples)).reshape(-1, SAMPLE_COLUMNS)
        return table, fell, healthy_hs_knee, healthy_hs_s

    def _make_record(
        self,
        samples: np.ndarray,
        *,
        duration_s: float,
        start_time: float,
        ste_s: float,
        toe_off_s: float,
        swe_s: float,
        speed: float,
        knee: dict[str, KneeImpedance],
        fell: bool,
        diverged: bool,
        index: int,
        healthy_hs_knee_rad: float,
        healthy_hs_s: float,
    ) -> StrideRecord:
        # samples columns: prosthetic knee, healthy knee, prosthetic hip, healthy hip (rad),
        # prosthetic touch, healthy touch (N), prosthetic heel and toe sphere centre height (m);
        # row i is the state i + 1 ticks after heel strike, so prepend nothing and treat the
        # series as covering the cycle.
        if samples.shape[0] == 0:
            samples = np.full((1, SAMPLE_COLUMNS), np.nan)
        n_samples = len(samples)
        angles_deg = np.rad2deg(samples[:, :4])
        if self._knee_noise_sd_deg > 0:
            angles_deg[:, :2] += self._rng.normal(0.0, self._knee_noise_sd_deg, (n_samples, 2))
        grf_bw = samples[:, 4:6] / self._weight_n
        window = max(1, round(GRF_SMOOTHING_S * CONTROL_RATE_HZ))
        kernel = np.full(window, 1.0 / window)
        peaks = [
            float(np.max(np.convolve(grf_bw[:, i], kernel, mode="valid")))
            if len(grf_bw) >= window
            else float("nan")
            for i in range(2)
        ]
        curves = _normalise(np.column_stack([angles_deg, grf_bw, _moving_average(grf_bw, window)]))

        def pct(event_s: float) -> float:
            if event_s < start_time or not duration_s > 0:
                return float("nan")
            return 100.0 * (event_s - start_time) / duration_s

        toe_off_pct = pct(toe_off_s)
        min_toe_clearance_mm = swing_grf_max_bw = float("nan")
        if math.isfinite(toe_off_pct):
            # Row i is at 100 (i + 1) / n % of the cycle: the rows of the swing window.
            first = max(0, math.ceil((toe_off_pct + SWING_MARGIN_PCT) * n_samples / 100.0) - 1)
            stop = math.floor((100.0 - SWING_MARGIN_PCT) * n_samples / 100.0)
            if first < stop:
                lowest_m = np.min(samples[first:stop, 6:8] - self._sphere_radius_m)
                min_toe_clearance_mm = 1000.0 * float(lowest_m)
                swing_grf_max_bw = float(np.max(grf_bw[first:stop, 0]))

        return StrideRecord(
            duration_s=duration_s,
            prosthetic_knee_deg=curves[:, 0],
            healthy_knee_deg=curves[:, 1],
            prosthetic_hip_deg=curves[:, 2],
            healthy_hip_deg=curves[:, 3],
            grf_prosthetic_bw=curves[:, 4],
            grf_healthy_bw=curves[:, 5],
            grf_peak_bw=max(peaks),
            prosthetic_knee_200hz_deg=angles_deg[:, 0].copy(),
            toe_off_pct=toe_off_pct,
            swe_onset_pct=pct(swe_s),
            speed_m_s=speed,
            knee=dict(knee),
            fell=fell,
            diverged=diverged,
            index=index,
            heel_strike_healthy_knee_deg=math.degrees(healthy_hs_knee_rad),
            healthy_heel_strike_pct=pct(healthy_hs_s),
            grf_prosthetic_smooth_bw=curves[:, 6],
            grf_healthy_smooth_bw=curves[:, 7],
            min_toe_clearance_mm=min_toe_clearance_mm,
            swing_grf_max_bw=swing_grf_max_bw,
            ste_onset_pct=pct(ste_s),
        )
