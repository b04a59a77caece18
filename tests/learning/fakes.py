"""A fake walker for fast, learnable agent and environment tests.

:class:`FakeWalker` has ``gait.Walker``'s stride interface (``step_stride(knee)`` returning a record
with ``prosthetic_knee_deg`` (101,), ``fell``, ``speed_m_s``, ``duration_s``; ``body.mass_kg``;
``n_strides``) but no physics: its prosthetic knee curve is the target plus a deviation linear in
the scaled SWE action,

    curve = target + carry · previous deviation + gain · Σ_j (u_j - u*_j) bump_j(ζ) + noise,

with three Gaussian bumps in swing extension (74, 84, 94 % of the cycle, SD 5 %), so tracking is
perfect (up to noise) at the known ``u*``. It falls every ``fall_every``-th stride if asked to.
Like ``gait.Walker`` it can ``restart(seed=None)``: back to no carried-over deviation, with the
noise stream replayed from its start or reseeded.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np

from kneestudy.gait.targets import normative_knee_deg
from kneestudy.learning.actions import ActionScaling

BUMP_CENTRES = (0.74, 0.84, 0.94)
BUMP_SD = 0.05


def bumps() -> np.ndarray:
    """The three deviation shapes, shape ``(3, 101)``, peak 1."""
    phase = np.linspace(0.0, 1.0, 101)
    return np.array([np.exp(-0.5 * ((phase - c) / BUMP_SD) ** 2) for c in BUMP_CENTRES])


class FakeWalker:
    """See the module docstring. Only the SWE phase matters; other phases are ignored."""

    def __init__(
        self,
        seed: int,
        *,
        optimum: tuple[float, float, float] = (0.5, 0.3, -0.4),
        gain_deg: float = 12.0,
        carry: float = 0.0,
        noise_sd_deg: float = 1.0,
        fall_every: int | None = None,
        mass_kg: float = 75.0,
    ) -> None:
        self.body = SimpleNamespace(mass_kg=mass_kg)
        self.scaling = ActionScaling(("swe",), mass_kg)
        self.optimum = np.asarray(optimum, dtype=float)
        self.rng = np.random.default_rng(seed)
        self.target = normative_knee_deg()
        self.bumps = bumps()
        self.gain_deg, self.carry, self.noise_sd_deg = gain_deg, carry, noise_sd_deg
        self.fall_every = fall_every
        self.deviation = np.zeros(101)
        self.n_strides = 0
        self.naive_strides = 0
        self.actions: list[np.ndarray] = []
        self.last_curve = np.full(101, np.nan)
        self.n_restarts = 0
        self._start_rng_state = self.rng.bit_generator.state

    def restart(self, *, seed: int | None = None) -> None:
        """As ``gait.Walker.restart``: ``None`` replays the noise from the start, a seed reseeds."""
        if seed is None:
            self.rng.bit_generator.state = self._start_rng_state
        else:
            self.rng = np.random.default_rng(seed)
        self.deviation = np.zeros(101)
        self.n_restarts += 1

    def step_stride(self, knee: dict[str, Any] | None = None) -> SimpleNamespace:
        knee = dict(knee or {})
        if not knee:
            self.naive_strides += 1
        u = self.scaling.from_knee({"swe": knee.get("swe", self.scaling.naive["swe"])})
        self.actions.append(u)
        self.n_strides += 1
        fell = self.fall_every is not None and self.n_strides % self.fall_every == 0
        self.deviation = (
            self.carry * self.deviation + self.gain_deg * (u - self.optimum) @ self.bumps
        )
        curve = self.target + self.deviation + self.rng.normal(0.0, self.noise_sd_deg, 101)
        self.last_curve = curve
        if fell:
            self.deviation = np.zeros(101)
        return SimpleNamespace(
            prosthetic_knee_deg=curve, fell=fell, speed_m_s=1.2, duration_s=1.1, diverged=False
        )
