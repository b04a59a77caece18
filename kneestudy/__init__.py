"""kneestudy: virtual clinical studies of RL control of an active knee prosthesis."""

__version__ = "0.1.0"
