"""Code verification: MuJoCo, set up as the walker's model is, against analytic solutions.

Two bodies built with ``mujoco.MjSpec`` on the walker's own solver settings (timestep,
integrator, solver, iterations, tolerance, cone, Jacobian, gravity, copied from a compiled
walker model, so the check follows ``gait/model.py``):

* a passive pendulum (one hinge, a point mass, no damping) released from rest, whose period is
  ``4 sqrt(L/g) K(sin^2(theta0/2))`` exactly (``scipy.special.ellipk``) and ``2 pi sqrt(L/g)``
  for a small angle;
* a free rigid body falling without contact, at ``z0 - g t^2 / 2``.

At the walker's timestep both agree to a tight tolerance, and the error shrinks as the timestep
is halved at the order of the integrator: MuJoCo's implicit-fast integrator without damping is
the semi-implicit (symplectic) Euler method, whose period error is second order,
``-(omega dt)^2 / 24`` for small swings, and whose fall is exactly ``z0 - g t^2/2 - g t dt/2``:
first order.
"""

from __future__ import annotations

import itertools
import math

import mujoco
import numpy as np
import pytest
from scipy.special import ellipk

from kneestudy.cohort import Subject
from kneestudy.gait import build_spec
from kneestudy.gait.model import TIMESTEP_S

#: Timesteps of the convergence checks: the walker's and two coarser ones, halving.
TIMESTEPS_S = (4 * TIMESTEP_S, 2 * TIMESTEP_S, TIMESTEP_S)
PENDULUM_LENGTH_M = 1.0
PENDULUM_SECONDS = 20.0
FALL_SECONDS = 1.0
FALL_START_M = 10.0


@pytest.fixture(scope="module")
def walker_options() -> mujoco.MjOption:
    """The solver options of a compiled walker model (the default subject)."""
    return build_spec(Subject.from_anthropometry(1.75, 75.0, "male")).compile().opt


def _spec(options: mujoco.MjOption, timestep_s: float) -> mujoco.MjSpec:
    """An empty spec on the walker's solver settings, at ``timestep_s``."""
    spec = mujoco.MjSpec()
    spec.compiler.inertiafromgeom = 0  # as the walker: inertias set explicitly
    spec.option.timestep = timestep_s
    spec.option.integrator = options.integrator
    spec.option.solver = options.solver
    spec.option.iterations = options.iterations
    spec.option.tolerance = options.tolerance
    spec.option.cone = options.cone
    spec.option.jacobian = options.jacobian
    spec.option.gravity = options.gravity
    spec.option.disableflags = options.disableflags
    spec.option.enableflags = options.enableflags
    return spec


def _gravity(options: mujoco.MjOption) -> float:
    return -float(options.gravity[2])


def pendulum_period_s(options: mujoco.MjOption, timestep_s: float, theta0_rad: float) -> float:
    """The mean period of a point-mass pendulum released from rest at ``theta0_rad``.

    Each period is the time between downward zero crossings of the hinge angle, each crossing
    interpolated linearly between steps (the angle's curvature is zero there).
    """
    spec = _spec(options, timestep_s)
    bob = spec.worldbody.add_body(name="bob")
    bob.add_joint(name="hinge", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 1.0, 0.0])
    bob.mass = 1.0
    bob.ipos = [0.0, 0.0, -PENDULUM_LENGTH_M]
    bob.inertia = [1e-9, 1e-9, 1e-9]  # a point mass: its own inertia is negligible
    model = spec.compile()
    assert model.dof_damping[0] == 0.0 and model.dof_armature[0] == 0.0
    assert model.dof_frictionloss[0] == 0.0
    data = mujoco.MjData(model)
    data.qpos[0] = theta0_rad
    steps = round(PENDULUM_SECONDS / timestep_s)
    angle = np.empty(steps + 1)
    angle[0] = data.qpos[0]
    for step in range(steps):
        mujoco.mj_step(model, data)
        angle[step + 1] = data.qpos[0]
    at = np.flatnonzero((angle[:-1] > 0.0) & (angle[1:] <= 0.0))
    crossings = timestep_s * (at + angle[at] / (angle[at] - angle[at + 1]))
    assert len(crossings) >= 5
    return float(np.mean(np.diff(crossings)))


def exact_period_s(g: float, theta0_rad: float) -> float:
    """The exact period of a simple pendulum of amplitude ``theta0_rad``."""
    return 4.0 * math.sqrt(PENDULUM_LENGTH_M / g) * float(ellipk(math.sin(theta0_rad / 2) ** 2))


def fall_height_m(options: mujoco.MjOption, timestep_s: float) -> tuple[float, float]:
    """The height of a free rigid body (no contact) after ``FALL_SECONDS``, and the time."""
    spec = _spec(options, timestep_s)
    block = spec.worldbody.add_body(name="block", pos=[0.0, 0.0, FALL_START_M])
    block.add_freejoint()
    block.mass = 2.0
    block.inertia = [0.1, 0.2, 0.3]
    model = spec.compile()
    data = mujoco.MjData(model)
    for _ in range(round(FALL_SECONDS / timestep_s)):
        mujoco.mj_step(model, data)
    return float(data.qpos[2]), float(data.time)


def test_the_check_runs_on_the_walkers_settings(walker_options):
    assert walker_options.timestep == TIMESTEP_S
    assert walker_options.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec = _spec(walker_options, TIMESTEP_S)
    model = spec.compile()
    for name in ("timestep", "integrator", "solver", "iterations", "tolerance", "cone"):
        assert getattr(model.opt, name) == getattr(walker_options, name), name
    assert np.array_equal(model.opt.gravity, walker_options.gravity)


@pytest.mark.parametrize("theta0_rad", [0.1, 1.0])
def test_the_pendulum_period_matches_the_elliptic_integral(walker_options, theta0_rad):
    g = _gravity(walker_options)
    period = pendulum_period_s(walker_options, TIMESTEP_S, theta0_rad)
    exact = exact_period_s(g, theta0_rad)
    # Semi-implicit Euler's period error, -(omega dt)^2 / 24 = -4.1e-7 for small swings.
    assert period == pytest.approx(exact, rel=1e-6)
    if theta0_rad <= 0.1:
        # The small-angle period differs from the exact one by theta0^2 / 16 (6e-4 here).
        small = 2.0 * math.pi * math.sqrt(PENDULUM_LENGTH_M / g)
        assert period == pytest.approx(small, rel=1e-3)
        assert period / small - 1.0 == pytest.approx(theta0_rad**2 / 16, rel=0.02)


def test_the_pendulum_period_error_shrinks_at_second_order(walker_options):
    theta0 = 0.1
    g = _gravity(walker_options)
    exact = exact_period_s(g, theta0)
    errors = [abs(pendulum_period_s(walker_options, dt, theta0) - exact) for dt in TIMESTEPS_S]
    assert errors[0] > errors[1] > errors[2] > 0.0
    orders = [math.log2(coarse / fine) for coarse, fine in itertools.pairwise(errors)]
    assert orders == pytest.approx([2.0, 2.0], abs=0.1)
    omega = math.sqrt(g / PENDULUM_LENGTH_M)
    assert errors[-1] / exact == pytest.approx((omega * TIMESTEP_S) ** 2 / 24, rel=0.05)


def test_a_falling_body_follows_z0_minus_half_g_t_squared(walker_options):
    g = _gravity(walker_options)
    errors = []
    for dt in TIMESTEPS_S:
        height, t = fall_height_m(walker_options, dt)
        assert t == pytest.approx(FALL_SECONDS, abs=1e-9)
        error = height - (FALL_START_M - 0.5 * g * t**2)
        # Semi-implicit Euler: exactly -g t dt / 2 below the analytic fall (4.9 mm at 1 ms).
        assert error == pytest.approx(-0.5 * g * t * dt, rel=1e-8)
        errors.append(abs(error))
    assert errors[-1] < 5e-3
    assert errors[0] > errors[1] > errors[2]
    orders = [math.log2(coarse / fine) for coarse, fine in itertools.pairwise(errors)]
    assert orders == pytest.approx([1.0, 1.0], abs=1e-6)
