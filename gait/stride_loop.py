"""The compiled stride loop (``gait/_stride.c``) behind the Python reference.

``Walker._walk_one`` walks a stride tick by tick in Python: ``mj_step``, eight samples,
:meth:`gait.controller.GaitController.update`. That loop is the reference researchers read and
edit. ``gait/_stride.c`` does the same arithmetic in the same order in one call per stride,
calling MuJoCo's ``mj_step`` itself, and gives bit-identical records
(``tests/gait/test_stride_loop.py`` walks both on the test bodies, falls, restarts, divergence
and perturbed bodies included). The controller object stays the one source of state: its state
is copied into the C struct before a stride and back after it, so anything done between strides
(restarts, ``reset_state``, new knee settings) works on either path.

It is built at install (``setup.py``, optional: without a C compiler the install still
succeeds) against the headers of the MuJoCo it was built with. MuJoCo's structs change between
versions, so the library is used only when the MuJoCo imported now is that version; otherwise,
or when it was not built, walkers use the Python loop and the first one says so in one line
(:func:`notice`). The build also records the SHA-256 of the reference (``controller.py`` and
``walker.py``): after an edit to either, walkers use the Python loop, which holds the edit, until
kneestudy is reinstalled and the compiled loop rebuilt from the same logic.
``KNEESTUDY_STRIDE_LOOP=python`` chooses the Python loop, ``=compiled`` refuses to walk without
the compiled one.

A MuJoCo error inside a compiled stride (``mju_error``) is caught in C and raised here as
``mujoco.FatalError``, as the bindings raise it from ``mj_step``.
"""

from __future__ import annotations

import ctypes
import glob
import hashlib
import math
import os
import sys
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from kneestudy.gait.controller import (
    FALL_PITCH_BACKWARD_RAD,
    FALL_PITCH_FORWARD_RAD,
    PEAK_FLEXION_MIN_RAD,
    STE_ONSET_DORSIFLEXION_RAD,
    SWE_ONSET_RATE_RAD_S,
    GaitController,
    SwingState,
)
from kneestudy.gait.model import SIDES
from kneestudy.gait.prosthesis import PHASES, KneePhase
from kneestudy.infra.errors import InputError

__all__ = [
    "ENVIRONMENT_VARIABLE",
    "CompiledStride",
    "StrideLoopError",
    "check_environment",
    "loop_choice",
    "notice",
    "usable",
]

#: Chooses the stride loop: ``auto`` (default: compiled when it is usable), ``python`` or
#: ``compiled`` (refuse to walk without it).
ENVIRONMENT_VARIABLE = "KNEESTUDY_STRIDE_LOOP"
_CHOICES = ("auto", "python", "compiled")

_int, _double = ctypes.c_int, ctypes.c_double
_GAIT_FIELDS = (
    "swing_flex_s",
    "knee_extended_rad",
    "balance_cd",
    "balance_cv",
    "prosthetic_thigh_flex_rad",
    "thigh_flex_rad",
    "knee_swing_flex_rad",
    "thigh_extend_rad",
    "knee_swing_extend_rad",
    "prosthetic_thigh_retract_rad",
    "thigh_retract_rad",
    "knee_swing_retract_rad",
    "hip_swing_kp",
    "hip_swing_kd",
    "torso_kp",
    "torso_kd",
    "torso_lean_rad",
    "load_s",
    "knee_load_kp",
    "knee_load_rad",
    "knee_stance_kp",
    "knee_stance_kd",
    "knee_stance_rad",
    "knee_swing_kp",
    "knee_swing_kd",
    "ankle_kp",
    "ankle_kd",
    "ankle_pushoff_rad",
    "pushoff_start_s",
    "ankle_stance_rad",
    "pushoff_hold_s",
    "ankle_swing_rad",
    "healthy_swing_time_scale",
)


class StrideLoopError(InputError):
    """``KNEESTUDY_STRIDE_LOOP`` holds an unknown value, or requires the compiled loop (or
    ``Walker(compiled=True)`` does) where it is not usable."""


class _Controller(ctypes.Structure):
    """Mirror of ``ks_controller`` in ``gait/_stride.c`` (same fields, same order)."""

    _fields_ = [
        ("root_z_q", _int),
        ("root_pitch_q", _int),
        ("root_pitch_v", _int),
        ("com_x", _int),
        ("com_vx", _int),
        ("hip_q", _int * 2),
        ("hip_v", _int * 2),
        ("knee_q", _int * 2),
        ("touch", _int * 2),
        ("ankle_x", _int * 2),
        ("act_hip", _int * 2),
        ("act_healthy_knee", _int),
        ("act_healthy_ankle", _int),
        ("act_prosthetic_knee", _int),
        ("prosthetic_knee_q", _int),
        ("prosthetic_knee_v", _int),
        ("prosthetic_ankle_q", _int),
        ("prosthetic_touch", _int),
        ("prosthetic", _int),
        ("healthy", _int),
        ("has_knee", _int),
        *((name, _double) for name in _GAIT_FIELDS),
        ("fall_z", _double),
        ("swing_ab_s", _double),
        ("swing_wait_s", _double),
        ("swing_hip_kd_over_kp", _double),
        ("torso_kd_over_kp", _double),
        ("contact_threshold_n", _double),
        ("preswing_limit_nm", _double),
        ("fall_pitch_forward_rad", _double),
        ("fall_pitch_backward_rad", _double),
        ("ste_onset_dorsiflexion_rad", _double),
        ("peak_flexion_min_rad", _double),
        ("swe_onset_rate_rad_s", _double),
        ("knee_stiffness", _double * 4),
        ("knee_damping", _double * 4),
        ("knee_setpoint_rad", _double * 4),
        ("stance", _int),
        ("swing", _int),
        ("knee_phase", _int),
        ("swing_state", _int),
        ("loaded", _int),
        ("preswing", _int),
        ("step_start_s", _double),
        ("duration_factor", _double),
        ("speed_ref_m_s", _double),
        ("ste_onset_s", _double),
        ("toe_off_s", _double),
        ("swe_onset_s", _double),
        ("setpoint_rad", _double),
    ]


class _Stride(ctypes.Structure):
    """Mirror of ``ks_stride`` in ``gait/_stride.c``."""

    _fields_ = [
        ("nstep", _int),
        ("capacity", _int),
        ("sample_q", _int * 4),
        ("sample_touch", _int * 2),
        ("sample_z", _int * 2),
        ("start_time", _double),
        ("deadline", _double),
        ("samples", ctypes.POINTER(_double)),
        ("n_ticks", _int),
        ("fell", _int),
        ("healthy_hs_knee", _double),
        ("healthy_hs_s", _double),
        ("error", ctypes.c_char * 512),
    ]


#: The offsets ``ks_layout`` reports, in its order.
_LAYOUT = (
    ctypes.sizeof(_Controller),
    ctypes.sizeof(_Stride),
    *(
        getattr(structure, name).offset
        for structure, name in (
            (_Controller, "has_knee"),
            (_Controller, "swing_flex_s"),
            (_Controller, "healthy_swing_time_scale"),
            (_Controller, "fall_z"),
            (_Controller, "swe_onset_rate_rad_s"),
            (_Controller, "knee_stiffness"),
            (_Controller, "stance"),
            (_Controller, "step_start_s"),
            (_Controller, "setpoint_rad"),
            (_Stride, "start_time"),
            (_Stride, "samples"),
            (_Stride, "n_ticks"),
            (_Stride, "healthy_hs_knee"),
            (_Stride, "error"),
        )
    ),
)


@dataclass(frozen=True)
class _Library:
    walk: Any
    step: int
    user_error: int


#: The Python reference the compiled loop mirrors (``setup.py`` hashes the same files).
REFERENCE_SOURCES = ("controller.py", "walker.py")


def reference_sha256() -> str:
    """SHA-256 of the reference's source files as they are now."""
    digest = hashlib.sha256()
    for name in REFERENCE_SOURCES:
        digest.update(Path(__file__).with_name(name).read_bytes())
    return digest.hexdigest()


def _library_path() -> Path | None:
    """The built library beside this module (``_stride.<platform tag>.so``), if any."""
    found = sorted(glob.glob(str(Path(__file__).with_name("_stride")) + "*.so"))
    return Path(found[0]) if found else None


@cache
def _load() -> tuple[_Library | None, str]:
    """The compiled loop, or None and why not (in words)."""
    path = _library_path()
    if path is None:
        return None, "the compiled stride loop is not built (no C compiler at install?)"
    try:
        library = ctypes.CDLL(str(path))
        version, layout = library.ks_mujoco_version, library.ks_layout
        built_from = library.ks_reference_sha256
    except (OSError, AttributeError) as error:  # AttributeError: built by an older kneestudy
        return None, (
            f"the compiled stride loop could not be loaded ({error}); reinstall kneestudy to "
            "rebuild it"
        )
    built_for = int(version())
    running = int(mujoco.mj_version())
    if built_for != running:
        return None, (
            f"the compiled stride loop was built for MuJoCo {built_for}, this is {running}; "
            "reinstall kneestudy to rebuild it"
        )
    built_from.restype = ctypes.c_char_p
    if built_from().decode() != reference_sha256():
        return None, (
            "gait/controller.py or gait/walker.py changed since the compiled stride loop was "
            "built from them; reinstall kneestudy to rebuild it"
        )
    size = len(_LAYOUT)
    reported = (ctypes.c_long * size)()
    layout.restype = ctypes.c_long
    layout(reported, ctypes.c_long(size))
    if tuple(reported) != _LAYOUT:
        return None, "the compiled stride loop's structs differ from gait/stride_loop.py"
    mujoco_library = glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*"))
    if not mujoco_library:
        return None, "MuJoCo's shared library was not found beside its bindings"
    # The bindings loaded this file already: dlopen returns the same instance.
    shared = ctypes.CDLL(mujoco_library[0])
    walk = library.ks_walk_stride
    walk.restype = _int
    walk.argtypes = [
        ctypes.c_void_p,
        ctypes.c_void_p,
        ctypes.c_void_p,
        ctypes.c_void_p,
        ctypes.POINTER(_Controller),
        ctypes.POINTER(_Stride),
    ]
    step = ctypes.cast(shared.mj_step, ctypes.c_void_p).value
    user_error = ctypes.addressof(ctypes.c_void_p.in_dll(shared, "mju_user_error"))
    return _Library(walk, int(step), int(user_error)), ""


def loop_choice() -> str:
    """``KNEESTUDY_STRIDE_LOOP`` (default ``auto``), checked.

    Raises:
        StrideLoopError: for another value.
    """
    choice = os.environ.get(ENVIRONMENT_VARIABLE, "auto").strip().lower() or "auto"
    if choice not in _CHOICES:
        raise StrideLoopError(
            f"{ENVIRONMENT_VARIABLE}={choice!r}: expected one of {', '.join(_CHOICES)}"
        )
    return choice


def check_environment() -> None:
    """``KNEESTUDY_STRIDE_LOOP`` is valid and, if it requires the compiled loop, that loop is
    usable: what the command line checks before any command starts.

    Raises:
        StrideLoopError: otherwise, naming why.
    """
    if loop_choice() == "compiled":
        usable(True)


@cache
def notice(reason: str) -> None:
    """Say once per process, in one line on stderr, that walkers use the Python loop."""
    print(f"kneestudy: {reason}; walking with the Python stride loop", file=sys.stderr)


def usable(compiled: bool | None = None) -> bool:
    """Whether a new walker walks with the compiled loop.

    Args:
        compiled: True requires it, False declines it, None (default) follows
            ``KNEESTUDY_STRIDE_LOOP`` (``auto``: use it when it is usable).

    Raises:
        StrideLoopError: the compiled loop is required but not usable (the reason named).
    """
    choice = loop_choice() if compiled is None else ("compiled" if compiled else "python")
    if choice == "python":
        return False
    library, reason = _load()
    if library is None:
        if choice == "compiled":
            raise StrideLoopError(reason)
        notice(reason)
        return False
    return True


class CompiledStride:
    """One walker's compiled stride: its addresses and parameters, packed once.

    Args:
        controller: the walker's controller (its state is copied in and out every stride).
        sample_q: qpos addresses of the prosthetic knee, healthy knee, prosthetic hip and
            healthy hip.
        sample_touch: sensordata addresses of the prosthetic and healthy touch sensors.
        sample_z: flat ``geom_xpos`` addresses of the prosthetic heel and toe spheres' z.
        max_ticks: the most controller ticks a stride can take (its deadline bounds them).
        nstep: physics steps per tick.
    """

    def __init__(
        self,
        controller: GaitController,
        *,
        sample_q: tuple[int, int, int, int],
        sample_touch: tuple[int, int],
        sample_z: tuple[int, int],
        max_ticks: int,
        nstep: int,
    ) -> None:
        library, reason = _load()
        if library is None:
            raise StrideLoopError(reason)
        self._library = library
        self.controller = controller
        c = _Controller()
        ctl = controller
        c.root_z_q, c.root_pitch_q, c.root_pitch_v = (
            ctl._root_z_q,
            ctl._root_pitch_q,
            ctl._root_pitch_v,
        )
        c.com_x, c.com_vx = ctl._com_x, ctl._com_vx
        for name, table in (
            ("hip_q", ctl._hip_q),
            ("hip_v", ctl._hip_v),
            ("knee_q", ctl._knee_q),
            ("touch", ctl._touch),
            ("ankle_x", ctl._ankle_x),
            ("act_hip", ctl._act_hip),
        ):
            getattr(c, name)[:] = [table[side] for side in SIDES]
        c.act_healthy_knee = ctl._act_healthy_knee
        c.act_healthy_ankle = ctl._act_healthy_ankle
        c.act_prosthetic_knee = ctl._act_prosthetic_knee
        c.prosthetic_knee_q = ctl._prosthetic_knee_q
        c.prosthetic_knee_v = ctl._prosthetic_knee_v
        c.prosthetic_ankle_q = ctl._prosthetic_ankle_q
        c.prosthetic_touch = ctl._prosthetic_touch
        c.prosthetic = SIDES.index(ctl.prosthetic)
        c.healthy = SIDES.index(ctl.healthy)
        for name in _GAIT_FIELDS:
            setattr(c, name, getattr(ctl.gait, name))
        c.fall_z = ctl._fall_z
        c.swing_ab_s = ctl._swing_ab_s
        c.swing_wait_s = ctl._swing_wait_s
        c.swing_hip_kd_over_kp = ctl._swing_hip_kd_over_kp
        c.torso_kd_over_kp = ctl._torso_kd_over_kp
        c.contact_threshold_n = ctl.contact_threshold_n
        c.preswing_limit_nm = ctl._preswing_limit_nm
        c.fall_pitch_forward_rad = FALL_PITCH_FORWARD_RAD
        c.fall_pitch_backward_rad = FALL_PITCH_BACKWARD_RAD
        c.ste_onset_dorsiflexion_rad = STE_ONSET_DORSIFLEXION_RAD
        c.peak_flexion_min_rad = PEAK_FLEXION_MIN_RAD
        c.swe_onset_rate_rad_s = SWE_ONSET_RATE_RAD_S
        self._c = c
        self._samples = np.empty((max_ticks, 8))
        s = _Stride()
        s.nstep, s.capacity = nstep, max_ticks
        s.sample_q[:] = sample_q
        s.sample_touch[:] = sample_touch
        s.sample_z[:] = sample_z
        s.samples = self._samples.ctypes.data_as(ctypes.POINTER(_double))
        self._s = s

    def _copy_in(self) -> None:
        ctl, c = self.controller, self._c
        c.has_knee = ctl.knee is not None
        if ctl.knee is not None:
            impedances = [ctl.knee[phase] for phase in PHASES]
            c.knee_stiffness[:] = [imp.stiffness_nm_per_rad for imp in impedances]
            c.knee_damping[:] = [imp.damping_nms_per_rad for imp in impedances]
            c.knee_setpoint_rad[:] = [math.radians(imp.equilibrium_deg) for imp in impedances]
        c.stance, c.swing = SIDES.index(ctl.stance), SIDES.index(ctl.swing)
        c.knee_phase, c.swing_state = ctl.knee_phase, ctl.swing_state
        c.loaded, c.preswing = ctl._loaded, ctl._preswing
        c.step_start_s, c.duration_factor = ctl.step_start_s, ctl.duration_factor
        c.speed_ref_m_s = ctl.speed_ref_m_s
        c.ste_onset_s, c.toe_off_s, c.swe_onset_s = ctl.ste_onset_s, ctl.toe_off_s, ctl.swe_onset_s
        c.setpoint_rad = ctl._knee_setpoint_rad

    def _copy_out(self) -> None:
        ctl, c = self.controller, self._c
        stance = SIDES[c.stance]
        if stance != ctl.stance:
            ctl.stance, ctl.swing = stance, SIDES[c.swing]
            ctl._set_roles()
        ctl.knee_phase, ctl.swing_state = KneePhase(c.knee_phase), SwingState(c.swing_state)
        ctl._loaded, ctl._preswing = bool(c.loaded), bool(c.preswing)
        ctl.step_start_s = c.step_start_s
        ctl.ste_onset_s, ctl.toe_off_s, ctl.swe_onset_s = c.ste_onset_s, c.toe_off_s, c.swe_onset_s
        ctl._knee_setpoint_rad = c.setpoint_rad

    def walk(
        self, model: mujoco.MjModel, data: mujoco.MjData, *, start_time: float, deadline: float
    ) -> tuple[np.ndarray, bool, float, float]:
        """Walk one stride from the controller's state.

        Returns:
            The samples, shape ``(ticks, 8)`` (a copy); whether it fell (a fall, a stall past
            ``deadline``, or MuJoCo's reset of a diverged state); the healthy knee angle, rad,
            and the time, s, of the last healthy heel strike (NaN and -inf if none).

        Raises:
            mujoco.FatalError: MuJoCo raised an error during the stride.
        """
        self._copy_in()
        s = self._s
        s.start_time, s.deadline = start_time, deadline
        s.healthy_hs_knee, s.healthy_hs_s = float("nan"), float("-inf")
        library = self._library
        code = library.walk(
            model._address,
            data._address,
            library.step,
            library.user_error,
            ctypes.byref(self._c),
            ctypes.byref(s),
        )
        self._copy_out()
        if code == -1:
            raise mujoco.FatalError(s.error.decode("utf-8", "replace"))
        if code == -2:  # the deadline bounds the ticks: this is a bug, not a user's error
            raise RuntimeError(f"a compiled stride overflowed its {s.capacity} ticks")
        samples = self._samples[: s.n_ticks].copy()
        return samples, bool(s.fell), s.healthy_hs_knee, s.healthy_hs_s
