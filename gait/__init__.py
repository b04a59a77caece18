"""gait layer: the subject's MuJoCo walker, its healthy-gait controller and the prosthetic knee."""

from gait.cycle import CYCLE_PCT, CYCLE_POINTS
from gait.model import build_model, build_spec
from gait.prosthesis import KNEE_PARAMETER_BOUNDS, PHASES, KneeImpedance, scaled_bounds
from gait.walker import StrideRecord, Walker, WalkerError, naive_knee

__all__ = [
    "CYCLE_PCT",
    "CYCLE_POINTS",
    "KNEE_PARAMETER_BOUNDS",
    "PHASES",
    "KneeImpedance",
    "StrideRecord",
    "Walker",
    "WalkerError",
    "build_model",
    "build_spec",
    "naive_knee",
    "scaled_bounds",
]
