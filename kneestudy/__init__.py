"""kneestudy: virtual clinical studies of RL control of an active knee prosthesis."""

from kneestudy.infra.envs import register_envs

__version__ = "0.1.0"

# gymnasium.make("kneestudy/KneeStride-v1") works after ``import kneestudy`` (the rl extra);
# registering imports Gymnasium only, not the environment (MuJoCo).
try:
    import gymnasium as _gymnasium
except ModuleNotFoundError:
    pass
else:
    register_envs(_gymnasium)
