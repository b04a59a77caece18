"""learning layer: state representations and costs (features), the linear Q-function (qfunction).

The agent and the Gymnasium environment build on these.
"""

from learning.features import extrema_state, fourier_state

__all__ = ["extrema_state", "fourier_state"]
