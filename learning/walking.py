"""What the learning layer needs of a walker, as ``typing.Protocol`` s.

``gait.Walker`` has all of it; the tests' fakes and a user's own walker need only what the code
that drives them reads: a tuner's fit needs a :class:`StrideWalker`, a ceiling search a
:class:`RestartableWalker`, an action box only a :class:`WeighedWalker`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol, runtime_checkable

from numpy.typing import ArrayLike

from kneestudy.gait.prosthesis import KneeImpedance

__all__ = ["BodyLike", "RestartableWalker", "StrideRecordLike", "StrideWalker", "WeighedWalker"]


class BodyLike(Protocol):
    """The walker's body, as a tuner reads it (``gait.Walker.body``, a ``cohort`` body)."""

    @property
    def mass_kg(self) -> float:
        """Body mass, kg (the naive impedances and the action box scale with it)."""
        ...


class StrideRecordLike(Protocol):
    """One walked stride, as a tuner reads it (``gait.StrideRecord`` has more)."""

    @property
    def prosthetic_knee_deg(self) -> ArrayLike:
        """The prosthetic knee curve, shape ``(101,)``, deg (a partial stride if it fell)."""
        ...

    @property
    def fell(self) -> bool:
        """Whether the stride fell, stalled or diverged (the walker has restarted itself)."""
        ...

    @property
    def speed_m_s(self) -> float:
        """Mean forward speed over the stride, m/s."""
        ...

    @property
    def duration_s(self) -> float:
        """Stride time, s."""
        ...


@runtime_checkable
class WeighedWalker(Protocol):
    """Anything with a body mass: enough to prepare a tuner's action box without walking."""

    @property
    def body(self) -> BodyLike:
        """The walker's body (``mass_kg`` is read)."""
        ...


@runtime_checkable
class StrideWalker(WeighedWalker, Protocol):
    """What a tuner needs of a walker: ``gait.Walker`` and the tests' fakes have it.

    Besides ``body.mass_kg`` and :meth:`step_stride`, a tuner reads, where the walker has them,
    ``n_strides`` (strides walked so far: a walker fitted again unchanged continues from its
    last state instead of warming up), ``subject`` and ``day`` (the subject and day walked, for
    ``best_fixed``'s own search walker and ``sb3``'s env).
    """

    def step_stride(self, knee: Mapping[str, KneeImpedance] | None = None) -> StrideRecordLike:
        """Walk one stride with the tuned phases' impedances (missing phases: naive)."""
        ...


@runtime_checkable
class RestartableWalker(StrideWalker, Protocol):
    """A walker that goes back to its saved steady state (``gait.Walker.restart``), as the
    ceiling search's common random numbers need."""

    def restart(self, *, seed: int | None = None) -> None:
        """Back to the state saved after warm-up; ``seed``: a fresh noise stream."""
        ...
