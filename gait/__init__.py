"""gait layer: the subject's MuJoCo walker, its healthy-gait controller and the prosthetic knee."""

if __name__ != "kneestudy.gait":  # one module, one name (pyproject.toml's package-dir)
    raise ImportError(f"import kneestudy.gait, not {__name__}: gait/ installs as kneestudy.gait")

from kneestudy.gait.cycle import CYCLE_PCT, CYCLE_POINTS
from kneestudy.gait.model import build_model, build_spec
from kneestudy.gait.prosthesis import KNEE_PARAMETER_BOUNDS, PHASES, KneeImpedance, scaled_bounds
from kneestudy.gait.walker import StrideRecord, Walker, WalkerError, naive_knee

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
