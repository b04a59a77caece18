"""Search for healthy-gait parameters with CMA-ES (rerunnable: ``python -m kneestudy.gait.tuning``).

The objective walks bodies spanning the cohort (``TUNING_BODIES``: 1.50 m/45 kg,
1.75 m/75 kg, 2.00 m/130 kg, 1.55 m/90 kg, 1.95 m/70 kg, each a nominal subject with
the default population's gait noise) with one parameter set scaled by body, and
scores (time and speed targets Froude-scaled by leg length):

* falls (heavily), and strides not walked;
* distance from human gait targets (``human_gait_cost``): stride time, speed,
  vertical GRF peak, healthy-knee stance and swing peaks, heel strike,
  correlation with the normative knee curve, stride alternation; and the
  prosthetic side of a powered-knee user: loading-response flexion, toe-off,
  swing peak and its timing, knee extension at heel strike, no toe scuff, a
  loading and a push-off GRF peak on both feet with a valley between and no
  larger heel transient, and the intact side loaded more and longer;
* robustness: with ``randomise_knee`` the prosthetic knee's phase impedances are
  redrawn within ``KNEE_PARAMETER_BOUNDS`` every stride, as an RL agent would.

Needs the optional ``cma`` package (``pip install -e ".[tune]"``). A search (10-30 minutes on 2
cores with the settings of the candidates) starts from the shipped defaults or, with ``--start
FILE``, from a ``GaitParameters(...)`` literal; ``--progress-file`` keeps the best so far.
``--emphasis`` counts the targets the shipped gait still misses once more (:func:`emphasis_cost`);
``--robustness`` adds the drawn subjects of :data:`ROBUSTNESS_SUBJECTS` to the objective
(``--subjects-falls-only`` scores them by their falls only, ``--subject-fall-cap N`` counts a
subject's falls at most N times). The best parameters are printed as a ``GaitParameters(...)``
literal to paste into ``gait/controller.py``. The shipped defaults are the candidate
``gait/tuning_candidates/cap_stage6_emphasis.txt``; that folder's ``README.md`` gives the
command of each search that led to it and how the candidates compare.
"""

from __future__ import annotations

import argparse
import ast
import math
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kneestudy.cohort import Subject
from kneestudy.gait.controller import REFERENCE_LEG_LENGTH_M, GaitParameters
from kneestudy.gait.metrics import summarise
from kneestudy.gait.prosthesis import PHASES, KneeImpedance, scaled_bounds
from kneestudy.gait.walker import Walker, WalkerError

#: (height m, mass kg) of the bodies the search walks.
TUNING_BODIES: tuple[tuple[float, float], ...] = (
    (1.50, 45.0),
    (1.75, 75.0),
    (2.00, 130.0),
    (1.55, 90.0),
    (1.95, 70.0),
)


#: Default-population subjects (cohort seed, index in ``cohort.generate(CohortSpec(), ...)``)
#: who fell on 3-25 of 60 naive strides at every walker seed and day with a gait tuned on the
#: nominal bodies only (the "no cap" column of ``gait/tuning_candidates/README.md``): one
#: with a soft prosthetic ankle (0.54 of the mean stiffness per kg), two with their drawn
#: segment proportions (e.g. the HAT's COM 8-9 % lower than nominal). ``--robustness`` adds
#: them to the objective so that the controller is robust to the population's individual
#: variation, not tuned to nominal bodies only.
ROBUSTNESS_SUBJECTS: tuple[tuple[int, int], ...] = ((21, 0), (23, 0), (20261218, 1))


def robustness_subjects() -> tuple[Subject, ...]:
    """The :data:`ROBUSTNESS_SUBJECTS` as drawn."""
    from kneestudy.cohort import CohortSpec, generate

    return tuple(
        list(generate(CohortSpec(), index + 1, seed=seed))[index]
        for seed, index in ROBUSTNESS_SUBJECTS
    )


def nominal_body(height_m: float, mass_kg: float) -> Subject:
    """A nominal subject of this body with the default population's gait noise."""
    return Subject.from_anthropometry(height_m, mass_kg, "male")


# ---------------------------------------------------------------- search space
#: Per-parameter search scale: log-space for gains and times, absolute for angles.
def _scale(name: str) -> tuple[str, float]:
    if name.endswith(("_kp", "_kd")) or name.endswith("_s") or name in ("balance_cd", "balance_cv"):
        return "log", 0.25
    if name == "speed_ref_m_s":
        return "lin", 0.15
    if name == "healthy_preswing_hip_nm_per_kg":  # an infinite cap stays infinite
        return "lin", 0.3
    return "lin", 0.08


def to_vector(params: GaitParameters, base: GaitParameters) -> np.ndarray:
    """Search coordinates of ``params`` around ``base`` (0 = base)."""
    out = []
    for name in GaitParameters.names():
        kind, scale = _scale(name)
        value, ref = getattr(params, name), getattr(base, name)
        if value == ref:  # also an infinite cap on both sides
            out.append(0.0)
        else:
            out.append(math.log(value / ref) / scale if kind == "log" else (value - ref) / scale)
    return np.array(out)


def from_vector(x: Sequence[float], base: GaitParameters) -> GaitParameters:
    """Inverse of ``to_vector``."""
    changes = {}
    for xi, name in zip(x, GaitParameters.names(), strict=True):
        kind, scale = _scale(name)
        ref = getattr(base, name)
        changes[name] = ref * math.exp(scale * xi) if kind == "log" else ref + scale * xi
    return base.with_values(**changes)


# ---------------------------------------------------------------- objective
@dataclass(frozen=True)
class Objective:
    """Configuration of one evaluation."""

    n_strides: int = 20
    randomise_knee: bool = False
    random_strides: int = 30
    bodies: tuple[tuple[float, float], ...] = TUNING_BODIES
    seed: int = 0
    #: Drawn subjects scored like the bodies (:func:`robustness_subjects`).
    subjects: tuple[Subject, ...] = ()
    #: Falls of a drawn subject's walk counted at most this many times (None: all), so that
    #: a subject who mostly walks pulls no harder than a nominal body's gait targets.
    subject_fall_cap: int | None = None
    #: Score drawn subjects by their falls only (their gait's distance from the targets left
    #: to the nominal bodies).
    subject_falls_only: bool = False
    #: Count the targets the walker has missed longest a second time (``emphasis_cost``).
    emphasis: bool = False


def _band(value: float, low: float, high: float, scale: float) -> float:
    """Squared distance outside ``[low, high]`` in units of ``scale``."""
    if value != value:
        return 25.0
    if value < low:
        return ((low - value) / scale) ** 2
    if value > high:
        return ((value - high) / scale) ** 2
    return 0.0


def _knee_sampler(rng: np.random.Generator, walker: Walker) -> Callable[[], dict]:
    bounds = scaled_bounds(walker.body.mass_kg)

    def draw() -> dict[str, KneeImpedance]:
        out = {}
        for phase in PHASES:
            low, high = bounds[phase]
            out[phase] = KneeImpedance(
                *(rng.uniform(a, b) for a, b in zip(_triple(low), _triple(high), strict=True))
            )
        return out

    return draw


def _triple(imp: KneeImpedance) -> tuple[float, float, float]:
    return imp.stiffness_nm_per_rad, imp.equilibrium_deg, imp.damping_nms_per_rad


def human_gait_cost(summary: dict, froude: float) -> float:
    """Distance of a walk's summary (``gait.metrics.summarise``) from human gait targets.

    Bands sit inside the target ranges that the walk tests check (``tests/gait/test_walker.py``)
    so that a walker on a band's edge keeps a margin. Healthy side: stride time and speed
    (Froude-scaled by ``froude``, the square root of the leg-length ratio), knee stance and
    swing peaks, heel strike, correlation with Winter. Prosthetic side (a powered-knee user):
    loading-response flexion, toe-off, swing peak and its timing, heel strike, toe scuff. Both
    feet: a loading and a push-off GRF peak, a valley below both and no heel transient above
    the loading peak; the intact side loaded at least as much and as long as the prosthetic
    side (unilateral transfemoral users stand longer on, and load more, the intact limb: e.g.
    Cutti et al. 2018, J NeuroEng Rehabil, stance and first-peak symmetry of 37 transfemoral
    users; Schmid-Zalaudek et al. 2022, PMID 35628810, stance time and push-off peak
    differences in 865 amputees).
    """
    healthy = summary["healthy_knee"]
    prosthetic = summary["prosthetic_knee"]
    cost = _band(summary["stride_time_s"]["mean"] / froude, 1.0, 1.15, 0.05)
    cost += _band(summary["speed_m_s"] / froude, 1.05, 1.35, 0.05)
    cost += _band(summary["grf_peak_bw"], 1.0, 1.32, 0.05)
    cost += _band(healthy["stance_peak_deg"], 10.0, 20.0, 3.0)
    cost += _band(healthy["swing_peak_deg"], 55.0, 65.0, 3.0)
    cost += _band(healthy["heel_strike_deg"], -1.0, 5.0, 2.0)
    cost += _band(summary["healthy_knee_corr_normative"], 0.95, 1.0, 0.02)
    cost += _band(prosthetic["stance_peak_deg"], 6.0, 14.0, 1.0)
    cost += _band(prosthetic["stance_peak_pct"], 8.0, 22.0, 4.0)
    cost += _band(summary["toe_off_pct"], 58.0, 64.0, 1.5)
    cost += _band(prosthetic["swing_peak_deg"], 57.0, 68.0, 1.5)
    cost += _band(prosthetic["swing_peak_pct"], 66.0, 75.0, 2.0)
    cost += _band(prosthetic["heel_strike_deg"], -1.0, 4.0, 1.0)
    cost += _band(summary["swing_foot_scuff_fraction"], 0.0, 0.03, 0.05)
    peaks = {}
    for side in ("prosthetic_foot", "healthy_foot"):
        foot = summary[side]
        loading, pushoff = foot["grf_loading_peak_bw"], foot["grf_pushoff_peak_bw"]
        cost += _band(loading, 1.03, 1.32, 0.05) + _band(pushoff, 1.03, 1.32, 0.05)
        cost += _band(min(loading, pushoff) - foot["grf_valley_bw"], 0.1, math.inf, 0.05)
        cost += _band(loading - foot["grf_heel_transient_bw"], 0.03, math.inf, 0.02)
        peaks[side] = max(loading, pushoff)
    cost += _band(peaks["healthy_foot"] - peaks["prosthetic_foot"], 0.0, math.inf, 0.03)
    stance_gap = summary["healthy_foot"]["stance_pct"] - summary["prosthetic_foot"]["stance_pct"]
    cost += _band(stance_gap, 0.0, math.inf, 1.5)
    return cost


def emphasis_cost(summary: dict) -> float:
    """The ``human_gait_cost`` terms of the targets still missed, counted once more.

    Loading-response timing and size of the prosthetic stance peak, the prosthetic and
    intact swing peaks, the intact stance peak, toe scuff (twice more), the intact push-off
    peak and the intact side loaded more and longer: the terms that searches with the
    pre-swing hip cap free trade against each other (``gait/tuning_candidates/README.md``).
    """
    prosthetic, healthy = summary["prosthetic_knee"], summary["healthy_knee"]
    intact, prosthesis = summary["healthy_foot"], summary["prosthetic_foot"]
    cost = _band(prosthetic["stance_peak_deg"], 6.0, 14.0, 1.0)
    cost += _band(prosthetic["stance_peak_pct"], 8.0, 22.0, 4.0)
    cost += _band(prosthetic["swing_peak_deg"], 57.0, 68.0, 1.5)
    cost += _band(healthy["swing_peak_deg"], 55.0, 65.0, 3.0)
    cost += _band(healthy["stance_peak_deg"], 10.0, 20.0, 3.0)
    cost += 2.0 * _band(summary["swing_foot_scuff_fraction"], 0.0, 0.03, 0.05)
    cost += _band(intact["grf_pushoff_peak_bw"], 1.03, 1.32, 0.05)
    intact_peak = max(intact["grf_loading_peak_bw"], intact["grf_pushoff_peak_bw"])
    prosthetic_peak = max(prosthesis["grf_loading_peak_bw"], prosthesis["grf_pushoff_peak_bw"])
    cost += _band(intact_peak - prosthetic_peak, 0.0, math.inf, 0.03)
    cost += _band(intact["stance_pct"] - prosthesis["stance_pct"], 0.0, math.inf, 1.5)
    return cost


def score_body(
    params: GaitParameters, height_m: float, mass_kg: float, objective: Objective
) -> tuple[float, dict]:
    """Cost of ``params`` on one nominal body (lower is better) and the walk's summary."""
    return score_subject(params, nominal_body(height_m, mass_kg), objective)


def score_subject(
    params: GaitParameters,
    subject: Subject,
    objective: Objective,
    *,
    fall_cap: int | None = None,
    falls_only: bool = False,
) -> tuple[float, dict]:
    """Cost of ``params`` on one subject (lower is better) and the walk's summary.

    ``fall_cap``: falls (naive and random-knee) counted at most this many times each;
    ``falls_only``: leave out the distance from the human gait targets.
    """
    try:
        walker = Walker(subject, seed=objective.seed, gait=params, warmup_strides=2)
    except WalkerError as error:
        return 1000.0 + 100.0 * max(0.0, 10.0 - error.walked_s), {"falls": -1}
    records = walker.walk(objective.n_strides)
    summary = summarise(records)
    falls = summary["falls"]
    cost = 60.0 * (falls if fall_cap is None else min(falls, fall_cap))
    if falls == len(records):
        return cost + 500.0, summary
    if not falls_only:
        leg_ratio = walker.body.leg_length_m / REFERENCE_LEG_LENGTH_M
        cost += human_gait_cost(summary, math.sqrt(leg_ratio))
        if objective.emphasis:
            cost += emphasis_cost(summary)
    ok = [r for r in records if not r.fell]
    if len(ok) > 2:
        hs = np.array([r.heel_strike_healthy_knee_deg for r in ok])
        cost += _band(float(np.mean(np.abs(np.diff(hs)))), 0.0, 1.0, 1.0)
    if objective.randomise_knee:
        # Robustness: the same user while the knee's impedances are redrawn every stride.
        draw = _knee_sampler(np.random.default_rng(objective.seed), walker)
        random_falls = sum(walker.step_stride(draw()).fell for _ in range(objective.random_strides))
        summary["random_knee_falls"] = random_falls
        cost += 40.0 * (random_falls if fall_cap is None else min(random_falls, fall_cap))
    return cost, summary


def evaluate(params: GaitParameters, objective: Objective) -> float:
    """Total cost over the objective's bodies and subjects."""
    bodies = sum(score_body(params, h, m, objective)[0] for h, m in objective.bodies)
    capped, falls_only = objective.subject_fall_cap, objective.subject_falls_only
    return bodies + sum(
        score_subject(params, s, objective, fall_cap=capped, falls_only=falls_only)[0]
        for s in objective.subjects
    )


def _evaluate_vector(args: tuple[np.ndarray, GaitParameters, Objective]) -> float:
    x, base, objective = args
    return evaluate(from_vector(x, base), objective)


def search(
    base: GaitParameters,
    objective: Objective,
    *,
    iterations: int,
    sigma: float = 0.5,
    population: int | None = None,
    workers: int = 2,
    seed: int = 1,
    progress_file: str | None = None,
) -> GaitParameters:
    """CMA-ES around ``base``; returns the best parameters found."""
    import cma

    options = {"seed": seed, "verbose": -9, "maxiter": iterations}
    if population:
        options["popsize"] = population
    es = cma.CMAEvolutionStrategy(np.zeros(len(GaitParameters.names())), sigma, options)
    best_x, best_f = np.zeros(len(GaitParameters.names())), evaluate(base, objective)
    print(f"start cost {best_f:.2f}", flush=True)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        while not es.stop():
            started = time.perf_counter()
            xs = es.ask()
            costs = list(pool.map(_evaluate_vector, [(x, base, objective) for x in xs]))
            es.tell(xs, costs)
            i = int(np.argmin(costs))
            if costs[i] < best_f:
                best_f, best_x = costs[i], np.array(xs[i])
                if progress_file:
                    Path(progress_file).write_text(format_parameters(from_vector(best_x, base)))
            print(
                f"iter {es.countiter:3d} best {best_f:8.2f} median {np.median(costs):8.2f} "
                f"({time.perf_counter() - started:.1f} s)",
                flush=True,
            )
    return from_vector(best_x, base)


def format_parameters(params: GaitParameters) -> str:
    """``GaitParameters(...)`` literal with 4 significant digits."""
    body = ",\n".join(f"    {n}={getattr(params, n):.4g}" for n in GaitParameters.names())
    return f"GaitParameters(\n{body},\n)"


def _number(node: ast.expr) -> float | None:
    """The value of a number literal (signed, or ``inf``), else None."""
    sign = 1.0
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        sign = -1.0 if isinstance(node.op, ast.USub) else 1.0
        node = node.operand
    if isinstance(node, ast.Name) and node.id == "inf":
        return sign * math.inf
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        return sign * float(node.value)
    return None


def parse_parameters(text: str) -> GaitParameters:
    """The ``GaitParameters(...)`` literal of ``format_parameters`` (or ``--progress-file``).

    Parsed, not evaluated: only ``GaitParameters(name=number, ...)`` is accepted (``inf``
    for an infinite cap); a name left out keeps its default. Raises ``ValueError`` naming
    what is wrong.
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as error:
        raise ValueError(f"not a GaitParameters(...) literal: {error.msg}") from None
    call = tree.body
    if not (
        isinstance(call, ast.Call)
        and isinstance(call.func, ast.Name)
        and call.func.id == "GaitParameters"
        and not call.args
    ):
        raise ValueError("not a GaitParameters(...) literal of keyword arguments")
    known = set(GaitParameters.names())
    values: dict[str, float] = {}
    for keyword in call.keywords:
        name = keyword.arg
        if name not in known:
            raise ValueError(f"unknown gait parameter {name!r}")
        if name in values:
            raise ValueError(f"gait parameter {name!r} given twice")
        value = _number(keyword.value)
        if value is None:
            raise ValueError(f"gait parameter {name!r} is not a number")
        values[name] = value
    return GaitParameters().with_values(**values)


def main(argv: Sequence[str] | None = None) -> None:
    """Command line of the search."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=40)
    parser.add_argument("--strides", type=int, default=20)
    parser.add_argument("--sigma", type=float, default=0.5)
    parser.add_argument("--population", type=int, default=None)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--randomise-knee", action="store_true")
    parser.add_argument("--random-strides", type=int, default=30)
    parser.add_argument("--one-body", action="store_true", help="tune on 1.75 m/75 kg only")
    parser.add_argument("--progress-file", help="write the best parameters here as they improve")
    parser.add_argument(
        "--start",
        help="start from the GaitParameters(...) literal in this file (default: the shipped ones)",
    )
    parser.add_argument(
        "--emphasis",
        action="store_true",
        help="count the longest-missed targets once more (emphasis_cost)",
    )
    parser.add_argument(
        "--robustness", action="store_true", help="add ROBUSTNESS_SUBJECTS to the objective"
    )
    parser.add_argument(
        "--subjects-falls-only",
        action="store_true",
        help="score the drawn subjects by their falls only",
    )
    parser.add_argument(
        "--subject-fall-cap",
        type=int,
        default=None,
        help="count a drawn subject's falls at most N times",
    )
    args = parser.parse_args(argv)
    start = GaitParameters()
    if args.start:
        try:
            start = parse_parameters(Path(args.start).read_text())
        except (OSError, ValueError) as error:
            print(f"gait.tuning: --start {args.start}: {error}", file=sys.stderr)
            raise SystemExit(2) from None
    objective = Objective(
        n_strides=args.strides,
        randomise_knee=args.randomise_knee,
        random_strides=args.random_strides,
        bodies=((1.75, 75.0),) if args.one_body else TUNING_BODIES,
        subjects=robustness_subjects() if args.robustness else (),
        subject_fall_cap=args.subject_fall_cap,
        subject_falls_only=args.subjects_falls_only,
        emphasis=args.emphasis,
    )
    best = search(
        start,
        objective,
        iterations=args.iterations,
        sigma=args.sigma,
        population=args.population,
        workers=args.workers,
        progress_file=args.progress_file,
    )
    print(format_parameters(best))
    for h, m in objective.bodies:
        cost, summary = score_body(best, h, m, objective)
        print(h, m, round(cost, 2), summary)
    for subject in objective.subjects:
        cost, summary = score_subject(best, subject, objective)
        print(subject.subject_id, subject.height_m, subject.mass_kg, round(cost, 2), summary)


if __name__ == "__main__":
    main()
