"""learning layer: state representations and stage costs, and the linear Q-function.

``learning.features`` holds the Fourier and extrema states of a stride's knee curve and the paper's
stage costs; ``learning.qfunction`` the quadratic Q-function fitted by the projected Bellman
equation. The agent and the Gymnasium environment build on these.
"""

from learning.features import extrema_state, fourier_state
from learning.qfunction import LinearQ

__all__ = ["LinearQ", "extrema_state", "fourier_state"]
