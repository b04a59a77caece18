"""The compiled stride loop (gait/_stride.c) against the Python reference loop, bit for bit."""

from __future__ import annotations

import dataclasses
import shutil
import threading
from pathlib import Path

import mujoco
import numpy as np
import pytest

from kneestudy.cli import main
from kneestudy.cohort import Subject
from kneestudy.gait import Walker, stride_loop
from kneestudy.gait.controller import SwingState, TickEvent
from kneestudy.gait.perturbation import Perturbation
from kneestudy.gait.prosthesis import PHASES, KneeImpedance, KneePhase

BUILT = stride_loop._library_path() is not None


@pytest.fixture(autouse=True)
def _fresh_loader():
    """Each test loads the library (or fails to) afresh, and leaves no cached state behind."""
    stride_loop._load.cache_clear()
    stride_loop.notice.cache_clear()
    yield
    stride_loop._load.cache_clear()
    stride_loop.notice.cache_clear()


def test_the_states_the_c_loop_numbers_are_the_python_enums():
    """gait/_stride.c uses the enums' values as plain ints."""
    assert [phase.name.lower() for phase in KneePhase] == list(PHASES)
    assert [phase.value for phase in KneePhase] == [0, 1, 2, 3]
    assert [(s.name, s.value) for s in SwingState] == [("FLEX", 0), ("EXTEND", 1), ("RETRACT", 2)]
    assert (TickEvent.FELL, TickEvent.NONE, TickEvent.STRIDE_END) == (-1, 0, 1)


def _require_compiled() -> None:
    if not BUILT and shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler here, so no compiled stride loop to compare")
    assert BUILT, "the compiled stride loop is not built: reinstall with `pip install -e .`"


def _assert_identical(python, compiled) -> None:
    assert len(python) == len(compiled)
    for a, b in zip(python, compiled, strict=True):
        for field in dataclasses.fields(a):
            x, y = getattr(a, field.name), getattr(b, field.name)
            if isinstance(x, np.ndarray):
                np.testing.assert_array_equal(x, y, err_msg=f"stride {a.index}: {field.name}")
            elif isinstance(x, float) and x != x:
                assert y != y, f"stride {a.index}: {field.name}"
            else:
                assert x == y, f"stride {a.index}: {field.name}: {x!r} != {y!r}"


def _random_knee(rng: np.random.Generator, mass_kg: float) -> dict[str, KneeImpedance]:
    scale = mass_kg / 75.0
    return {
        phase: KneeImpedance(
            float(rng.uniform(20.0, 300.0) * scale),
            float(rng.uniform(0.5, 8.0) * scale),
            float(rng.uniform(0.0, 60.0 if phase == "swf" else 15.0)),
        )
        for phase in PHASES
    }


def _script(walker: Walker) -> list:
    """Naive strides, random knees, a replayed restart and a reseeded one."""
    rng = np.random.default_rng(11)
    records = walker.walk(6)
    records += [walker.step_stride(_random_knee(rng, walker.body.mass_kg)) for _ in range(8)]
    walker.restart()
    records += walker.walk(3)
    walker.restart(seed=7)
    records += walker.walk(3)
    return records


@pytest.mark.parametrize(
    ("height_m", "mass_kg", "sex", "side"),
    [
        (1.75, 75.0, "male", "right"),
        (1.62, 64.0, "female", "left"),
        (1.50, 45.0, "female", "right"),
        (2.00, 130.0, "male", "right"),
    ],
)
def test_compiled_strides_are_bit_identical_on_the_test_bodies(height_m, mass_kg, sex, side):
    _require_compiled()
    subject = Subject.from_anthropometry(height_m, mass_kg, sex, amputation_side=side)
    python = Walker(subject, seed=2, compiled=False)
    compiled = Walker(subject, seed=2, compiled=True)
    assert (python.stride_loop, compiled.stride_loop) == ("python", "compiled")
    _assert_identical(_script(python), _script(compiled))
    np.testing.assert_array_equal(python.data.qpos, compiled.data.qpos)
    np.testing.assert_array_equal(python.model.actuator_gainprm, compiled.model.actuator_gainprm)


def test_falls_divergence_and_a_perturbed_body_are_bit_identical(default_subject):
    _require_compiled()
    # A knee held at 60 degrees through stance buckles: the walker falls and restarts.
    collapse = {
        phase: KneeImpedance(300.0, 2.0, 60.0 if phase in ("stf", "ste") else 10.0)
        for phase in PHASES
    }

    def script(walker: Walker) -> list:
        records = [walker.step_stride(collapse) for _ in range(3)]
        records += walker.walk(3)
        walker.data.qvel[:] = np.nan
        records += walker.walk(2)
        walker.data.qvel[:] = np.nan
        records += walker.walk(2)
        return records

    runs = {}
    for compiled in (False, True):
        walker = Walker(default_subject, seed=4, compiled=compiled)
        runs[compiled] = script(walker)
    _assert_identical(runs[False], runs[True])
    assert sum(r.fell and not r.diverged for r in runs[True]) >= 2  # the buckling knee fell
    assert sum(r.diverged for r in runs[True]) == 2
    perturbed = Perturbation("contact_stiffness", 2.0)
    _assert_identical(
        Walker(default_subject, seed=1, perturbation=perturbed, compiled=False).walk(8),
        Walker(default_subject, seed=1, perturbation=perturbed, compiled=True).walk(8),
    )


def test_a_mujoco_error_inside_a_compiled_stride_is_raised(default_subject):
    _require_compiled()
    walker = Walker(default_subject, seed=0, compiled=True, warmup_strides=1)
    walker.model.opt.integrator = 99
    with pytest.raises(mujoco.FatalError, match="invalid integrator"):
        walker.step_stride()
    # The bindings' own error handling is back in place after the compiled stride.
    with pytest.raises(mujoco.FatalError, match="invalid integrator"):
        mujoco.mj_step(walker.model, walker.data)
    walker.model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    walker.restart()
    assert not walker.step_stride().fell


def test_without_the_library_walkers_use_python_after_one_notice(
    default_subject, monkeypatch, capsys
):
    monkeypatch.setattr(stride_loop, "_library_path", lambda: None)
    walkers = [Walker(default_subject, seed=0, warmup_strides=1) for _ in range(2)]
    assert [w.stride_loop for w in walkers] == ["python", "python"]
    lines = capsys.readouterr().err.splitlines()
    assert lines == [
        "kneestudy: the compiled stride loop is not built (no C compiler at install?); "
        "walking with the Python stride loop"
    ]
    with pytest.raises(stride_loop.StrideLoopError, match="not built"):
        Walker(default_subject, seed=0, warmup_strides=1, compiled=True)


def test_a_library_built_for_another_mujoco_is_not_used(default_subject, monkeypatch, capsys):
    _require_compiled()
    monkeypatch.setattr(mujoco, "mj_version", lambda: 1)
    assert Walker(default_subject, seed=0, warmup_strides=1).stride_loop == "python"
    assert "was built for MuJoCo 4" in capsys.readouterr().err
    with pytest.raises(stride_loop.StrideLoopError, match=", this is 1; reinstall kneestudy"):
        stride_loop.usable(True)


def test_the_environment_variable_chooses_the_loop(default_subject, monkeypatch):
    monkeypatch.setenv(stride_loop.ENVIRONMENT_VARIABLE, "python")
    assert Walker(default_subject, seed=0, warmup_strides=1).stride_loop == "python"
    monkeypatch.setenv(stride_loop.ENVIRONMENT_VARIABLE, "fast")
    with pytest.raises(
        stride_loop.StrideLoopError,
        match="KNEESTUDY_STRIDE_LOOP='fast': expected one of auto, python, compiled",
    ):
        Walker(default_subject, seed=0, warmup_strides=1)


def test_an_edited_reference_makes_walkers_use_python(default_subject, monkeypatch, capsys):
    """After an edit to controller.py or walker.py the compiled loop would not hold it."""
    _require_compiled()
    monkeypatch.setattr(stride_loop, "reference_sha256", lambda: "0" * 64)
    assert Walker(default_subject, seed=0, warmup_strides=1).stride_loop == "python"
    assert "gait/controller.py or gait/walker.py changed since" in capsys.readouterr().err


def test_compiled_strides_in_two_threads_are_those_walked_alone(default_subject):
    """ctypes lets go of the GIL: walkers in threads walk concurrently, each its own strides,
    and a MuJoCo error in one thread is raised there while the other walks on."""
    _require_compiled()
    alone = Walker(default_subject, seed=5, compiled=True).walk(12)
    walkers = [Walker(default_subject, seed=5, compiled=True) for _ in range(2)]
    broken = Walker(default_subject, seed=0, compiled=True, warmup_strides=1)
    broken.model.opt.integrator = 99
    results: dict[int, list] = {}
    errors: list[BaseException] = []

    def walk(i: int) -> None:
        results[i] = walkers[i].walk(12)

    def fail() -> None:
        for _ in range(5):
            try:
                broken.step_stride()
            except mujoco.FatalError as error:
                errors.append(error)

    threads = [threading.Thread(target=walk, args=(i,)) for i in range(2)]
    threads.append(threading.Thread(target=fail))
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for i in range(2):
        _assert_identical(alone, results[i])
    assert len(errors) == 5 and all("invalid integrator" in str(e) for e in errors)


def test_the_command_line_refuses_a_bad_loop_choice_before_any_work(monkeypatch, capsys, tmp_path):
    out = tmp_path / "study"
    monkeypatch.setenv(stride_loop.ENVIRONMENT_VARIABLE, "fast")
    assert main(["run", "quickstart", "--out", str(out)]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "kneestudy run: error: KNEESTUDY_STRIDE_LOOP='fast': expected one of auto, python, compiled"
    ]
    monkeypatch.setenv(stride_loop.ENVIRONMENT_VARIABLE, "compiled")
    monkeypatch.setattr(stride_loop, "_library_path", lambda: None)
    assert main(["run", "quickstart", "--out", str(out)]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("kneestudy run: error: the compiled stride loop is not built")
    assert not out.exists()


def test_a_library_without_the_loop_is_not_used(default_subject, monkeypatch, capsys):
    """A stale or foreign shared library where the loop should be: one line, the Python loop."""
    foreign = sorted(Path(mujoco.__file__).parent.glob("libmujoco.so*"))[0]
    monkeypatch.setattr(stride_loop, "_library_path", lambda: foreign)
    assert Walker(default_subject, seed=0, warmup_strides=1).stride_loop == "python"
    err = capsys.readouterr().err
    assert "the compiled stride loop could not be loaded" in err and "reinstall" in err
