"""``kneestudy train``: train a Harmonic-RL agent on one subject, then compare it with naive."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from kneestudy import checks, jsonout
from kneestudy.commands.walk import add_subject_options, resolve_subject
from kneestudy.infra.errors import InputError
from kneestudy.progress import ProgressDisplay

#: Evaluation strides per controller (naive and learned) by default.
EVAL_STRIDES = 100
#: Tuned phases by default (the paper's: swing extension only).
DEFAULT_PHASES = ("swe",)
#: ``gait.PHASES``, spelled out so that the CLI starts without importing gait (MuJoCo).
PHASE_NAMES = ("stf", "ste", "swf", "swe")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``train`` subcommand."""
    parser = subparsers.add_parser(
        "train",
        help="train a Harmonic-RL agent on one subject and compare it with the naive controller",
        description=(
            "Train a HarmonicQAgent online on one subject (Fourier or extrema state), then walk "
            "the naive and the learned controller for the same evaluation strides (same walker "
            "seed: common random numbers) and print the Bellman-error and tracking results."
        ),
        epilog=(
            "Seeds: SeedSequence(--seed) spawns the training walker's, the evaluation walker's "
            "and the agent's seeds. Example: kneestudy train --representation fourier "
            "--strides 4000 --seed 0 --phases swf,swe --json"
        ),
    )
    parser.add_argument(
        "--representation",
        choices=("fourier", "time"),
        default="fourier",
        help="state representation: Fourier coefficients or knee extrema (default fourier)",
    )
    parser.add_argument(
        "--strides", type=int, default=4000, help="learning strides (default 4000 = 40 x 100)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the run (default 0)")
    parser.add_argument(
        "--day",
        type=int,
        default=0,
        help=(
            "session day that training, ceiling and evaluation all walk (the day's speed "
            "offset follows the subject and the day, not the seed; default 0)"
        ),
    )
    parser.add_argument(
        "--phases",
        default=",".join(DEFAULT_PHASES),
        metavar="LIST",
        help=(
            f"comma-separated phases whose impedances (K, θs, C) are tuned, any of "
            f"{','.join(PHASE_NAMES)} (default {','.join(DEFAULT_PHASES)})"
        ),
    )
    add_subject_options(parser)
    parser.add_argument(
        "--eval-strides",
        type=int,
        default=EVAL_STRIDES,
        metavar="N",
        help=f"evaluation strides per controller (default {EVAL_STRIDES})",
    )
    parser.add_argument(
        "--ceiling-strides",
        type=int,
        default=None,
        metavar="N",
        help=(
            "stride budget of the search for the best fixed setting of the tuned phases, the "
            "learner's ceiling (CMA-ES to convergence, learning.best_fixed; default the "
            "phases' default budget, 6264 strides for one phase, 12496 for four; 0: skip)"
        ),
    )
    parser.add_argument(
        "--no-safety",
        action="store_true",
        help="learn without safe exploration (the whole action box, as in the paper)",
    )
    parser.add_argument("--save-agent", metavar="FILE", help="write the trained agent (.npz)")
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument(
        "--plot",
        metavar="FILE",
        help="plot the normalised Bellman error and knee curves (.png, .svg or .pdf)",
    )
    parser.set_defaults(func=run)


def parse_phases(text: str) -> tuple[str, ...]:
    """The tuned phases of ``--phases`` (``"swf,swe"`` -> ``("swf", "swe")``), in the order given.

    Raises:
        InputError: an empty, unknown or repeated phase (field ``--phases``).
    """
    from kneestudy.learning.actions import check_phases

    try:
        return check_phases([name.strip() for name in text.split(",")])
    except InputError as error:
        raise InputError(f"{error.message}, got {text!r}", field="--phases") from None


#: The agent's learning batch (``HarmonicQAgent``'s default, Table I of the paper), strides.
BATCH_STRIDES = 100


def _check_arguments(args: argparse.Namespace) -> None:
    # Fewer learning strides than one batch would end before the first weight update.
    checks.stride_count(args.strides, "--strides", minimum=BATCH_STRIDES)
    checks.stride_count(args.eval_strides, "--eval-strides")
    checks.non_negative(args.day, "--day")
    if args.ceiling_strides not in (None, 0):
        from kneestudy.learning.ceiling import minimum_budget_strides

        least = minimum_budget_strides(parse_phases(args.phases))
        if args.ceiling_strides < least:
            raise InputError(
                f"must be 0 (no ceiling) or at least {least} for phases {args.phases} (the "
                f"walker's warm-up, the naive score, 2 CMA-ES generations and the "
                f"re-evaluation), got {args.ceiling_strides}",
                field="--ceiling-strides",
            )
    checks.non_negative(args.seed, "--seed")
    checks.output_file(args.plot, "--plot", suffixes=checks.FIGURE_SUFFIXES)
    checks.output_file(args.save_agent, "--save-agent")


def _summary(log: Sequence[Mapping[str, Any]]) -> tuple[float, int, float, np.ndarray]:
    standing = [entry for entry in log if not entry["fell"]]
    rmse = float(np.mean([e["knee_rmse_deg"] for e in standing])) if standing else float("nan")
    speed = float(np.mean([e["speed_m_s"] for e in standing])) if standing else float("nan")
    curves = np.array([e["curve_deg"] for e in standing]).reshape(len(standing), -1)
    return rmse, len(log) - len(standing), speed, curves


def run(args: argparse.Namespace) -> int:
    """Handler of ``kneestudy train``."""
    from kneestudy.learning.threads import single_blas_thread

    _check_arguments(args)
    with single_blas_thread():
        return _run(args)


def _policy_spread(log: Sequence[Mapping[str, Any]]) -> tuple[list[float], float]:
    """Mean walked action per component and the mean over components of its SD across strides."""
    actions = np.array([e["action"] for e in log if not e["fell"]])
    if actions.shape[0] < 2:
        return [float("nan")] * (actions.shape[1] if actions.ndim == 2 else 0), float("nan")
    return actions.mean(axis=0).tolist(), float(actions.std(axis=0, ddof=1).mean())


def _run(args: argparse.Namespace) -> int:
    from functools import partial

    from kneestudy.gait import Walker, WalkerError
    from kneestudy.learning.agent import DEFAULT_SAFETY, HarmonicQAgent
    from kneestudy.learning.seeds import seed_word
    from kneestudy.learning.session import Batch, train_and_evaluate

    phases = parse_phases(args.phases)
    subject = resolve_subject(args)
    # A fourth child leaves the first three (and so every earlier result) as they were.
    train_seq, eval_seq, agent_seq, ceiling_seq = np.random.SeedSequence(args.seed).spawn(4)
    eval_seed = seed_word(eval_seq)
    agent = HarmonicQAgent(
        representation=args.representation,
        phases=phases,
        random_state=agent_seq,
        safety=None if args.no_safety else DEFAULT_SAFETY,
    )
    display = ProgressDisplay()

    def show(batch: Batch) -> None:
        last = batch.iteration
        note = (
            ""
            if last is None
            else f"ΔBE {last['delta_be_pct']:.0f}% RMSE {last['mean_rmse_deg']:.1f} deg"
        )
        display.strides(
            batch.strides_done, batch.strides_total, label=f"train {args.representation}", note=note
        )

    try:
        session = train_and_evaluate(
            agent,
            subject,
            strides=args.strides,
            eval_strides=args.eval_strides,
            train_seed=seed_word(train_seq),
            eval_seed=eval_seed,
            on_batch=show,
            walker_factory=partial(Walker, day=args.day),
        )
    except WalkerError as error:
        print(f"kneestudy train: {error}", file=sys.stderr)
        return 1
    finally:
        display.close()
    if session.reason or session.naive_error:
        print(f"kneestudy train: {session.reason or session.naive_error}", file=sys.stderr)
        return 1
    naive_log, learned_log = session.naive, session.learned
    assert learned_log is not None  # a session that did not stop was evaluated
    train_s = session.train_s
    rmse_naive, falls_naive, speed_naive, curves_naive = _summary(naive_log)
    rmse_learned, falls_learned, speed_learned, curves_learned = _summary(learned_log)
    learned_knee = {
        phase: {
            name: float(np.mean([getattr(e["knee"][phase], name) for e in learned_log]))
            for name in ("stiffness_nm_per_rad", "equilibrium_deg", "damping_nms_per_rad")
        }
        for phase in agent.scaling_.phases
    }
    action_mean, action_sd = _policy_spread(learned_log)
    ceiling = _ceiling(args, subject, phases, ceiling_seq, eval_seed, naive_log, learned_log)
    result = {
        "subject_id": subject.subject_id,
        "representation": args.representation,
        "phases": list(phases),
        "strides": args.strides,
        "seed": args.seed,
        "day": args.day,
        "safety": not args.no_safety,
        "delta_be_pct": agent.delta_be_pct_,
        "be_heldout": agent.be_heldout_,
        "be_no_control_heldout": agent.be_no_control_heldout_,
        "delta_be_paper_pct": agent.delta_be_paper_pct_,
        "be_initial": agent.be_initial_,
        "be_final": agent.be_final_,
        "iterations": agent.n_iterations_,
        "iterations_to_convergence": agent.iterations_to_convergence_,
        "rmse_naive_deg": rmse_naive,
        "rmse_learned_deg": rmse_learned,
        "eval_strides": args.eval_strides,
        "eval_falls_naive": falls_naive,
        "eval_falls_learned": falls_learned,
        "speed_naive_m_s": speed_naive,
        "speed_learned_m_s": speed_learned,
        "knee_learned": learned_knee,
        **ceiling,
        "policy_action_mean": action_mean,
        "policy_action_sd": action_sd,
        "trust_radius_final": agent.iteration_log_[-1]["trust_radius"],
        "falls": agent.n_falls_,
        "warmup_strides": agent.n_warmup_strides_,
        "train_s": train_s,
        "strides_per_s": args.strides / train_s,
    }
    if args.save_agent:
        result["agent_file"] = str(agent.save(args.save_agent))
    if args.plot:
        _plot(args.plot, agent, curves_naive, curves_learned, title=_title(result))
    if args.json:
        print(jsonout.dumps(result))
    else:
        _print_table(result)
    return 0


def _ceiling(
    args: argparse.Namespace,
    subject: Any,
    phases: tuple[str, ...],
    sequence: np.random.SeedSequence,
    eval_seed: int,
    naive_log: Sequence[Mapping[str, Any]],
    learned_log: Sequence[Mapping[str, Any]],
) -> dict[str, Any]:
    """The best fixed setting (searched on its own walker of the same day), walked on the
    evaluation strides exactly as the naive and the learned controller were.

    Its RMSE comes from a fresh walker with the evaluation seed and day, the same naive warm-up
    first (``learning.ceiling.walk_setting``), so stride ``i`` of the three controllers meets
    the same gait noise (common random numbers) and ``gain_fraction_of_ceiling = (naive -
    learned) / (naive - best fixed)`` compares them on one footing: 1 means the learner did as
    well as the best constant setting, more than 1 that it beat it (it adapts), 0 that it did no
    better than naive; its 95 % CI resamples the strides jointly (``learning.gain_fraction``).
    NaN when the best fixed setting is no better than naive.
    """
    from kneestudy.gait import Walker
    from kneestudy.learning.ceiling import best_fixed, gain_fraction, walk_setting

    if args.ceiling_strides == 0:
        return {
            "rmse_best_fixed_deg": None,
            "gain_fraction_of_ceiling": None,
            "gain_fraction_ci": None,
            "best_fixed": None,
        }
    from kneestudy.learning.seeds import seed_word

    display = ProgressDisplay()

    def show(spent: int, budget: int, best_deg: float) -> None:
        display.strides(spent, budget, label="ceiling search", note=f"best {best_deg:.2f} deg")

    seed = seed_word(sequence, bits=32)
    try:
        found = best_fixed(
            subject,
            phases=phases,
            seed=seed,
            day=args.day,
            budget_strides=args.ceiling_strides,
            on_generation=show,
        )
    finally:
        display.close()
    walked = walk_setting(
        Walker(subject, seed=eval_seed, day=args.day), found.knee, args.eval_strides
    )
    rmse = walked.rmse_deg
    standing = rmse[np.isfinite(rmse)]
    rmse_best = float(np.mean(standing)) if len(standing) else float("nan")

    def per_stride(log: Sequence[Mapping[str, Any]]) -> np.ndarray:
        return np.array([math.nan if e["fell"] else e["knee_rmse_deg"] for e in log])

    fraction = gain_fraction(per_stride(naive_log), per_stride(learned_log), rmse, seed=seed)
    search = found.to_dict()
    # The search's own re-evaluation walked another noise stream: its RMSEs stay in the search
    # summary under their names, and the figures of this run are the evaluation strides'.
    search_summary = {
        "search_reevaluation": {
            key: search.pop(key)
            for key in (
                "rmse_deg",
                "rmse_naive_deg",
                "improvement_deg",
                "rmse_se_deg",
                "rmse_naive_se_deg",
                "improvement_se_deg",
            )
        }
    }
    return {
        "rmse_best_fixed_deg": rmse_best,
        "gain_fraction_of_ceiling": fraction.estimate,
        "gain_fraction_ci": [fraction.ci_low, fraction.ci_high],
        "best_fixed": {**search, **search_summary, "eval_falls": int(len(rmse) - len(standing))},
    }


def _title(result: dict[str, Any]) -> str:
    return (
        f"{result['subject_id']}: {result['representation']}, {result['strides']} strides, "
        f"seed {result['seed']}"
    )


def _plot(
    path: str, agent: Any, curves_naive: np.ndarray, curves_learned: np.ndarray, *, title: str
) -> None:
    from matplotlib.figure import Figure

    from kneestudy.learning.plotting import plot_bellman_error, plot_knee_curves

    figure = Figure(figsize=(11.0, 4.2), layout="constrained")
    be_ax, knee_ax = figure.subplots(1, 2)
    plot_bellman_error(agent.iteration_log_, agent.be_initial_, ax=be_ax)
    be_ax.set_title("normalised average Bellman error")
    plot_knee_curves(
        {"naive (before)": curves_naive, "learned (after)": curves_learned},
        agent.representation_.target_deg,
        ax=knee_ax,
    )
    knee_ax.set_title("prosthetic knee, evaluation strides")
    figure.suptitle(title)
    figure.savefig(path, dpi=120)


def _print_table(result: dict[str, Any]) -> None:
    print(_title(result))
    print(
        f"Bellman error  ΔBE {result['delta_be_pct']:.1f}% against no control, held out "
        f"({result['be_no_control_heldout']:.4g} -> {result['be_heldout']:.4g}); "
        f"eq. 18 as printed {result['delta_be_paper_pct']:.1f}%; "
        f"{result['iterations']} iterations, converged after {result['iterations_to_convergence']}"
    )
    print(
        f"knee RMSE      naive {result['rmse_naive_deg']:.2f} deg -> learned "
        f"{result['rmse_learned_deg']:.2f} deg ({result['eval_strides']} strides each)"
    )
    print(
        f"speed          naive {result['speed_naive_m_s']:.2f} m/s, learned "
        f"{result['speed_learned_m_s']:.2f} m/s"
    )
    for phase, knee in result["knee_learned"].items():
        print(
            f"learned {phase:4s}   K {knee['stiffness_nm_per_rad']:.1f} N·m/rad, "
            f"θs {knee['equilibrium_deg']:.1f} deg, C {knee['damping_nms_per_rad']:.2f} N·m·s/rad"
        )
    if result["rmse_best_fixed_deg"] is not None:
        low, high = result["gain_fraction_ci"]
        search = result["best_fixed"]
        print(
            f"ceiling        best fixed setting {result['rmse_best_fixed_deg']:.2f} deg on the "
            f"same strides: the learner reached {100 * result['gain_fraction_of_ceiling']:.0f}% "
            f"(95% CI {100 * low:.0f} to {100 * high:.0f}%) of its gain over naive "
            f"({search['strides_spent']} strides of search, {search['generations']} "
            f"generations, stopped: {search['stop_reason']})"
        )
    print(
        f"policy         action SD {result['policy_action_sd']:.3f} scaled units across "
        f"evaluation strides; safety {'on' if result['safety'] else 'off'}, trust radius "
        f"{result['trust_radius_final']:.2f}"
    )
    print(
        f"falls          {result['falls']} while learning, {result['eval_falls_naive']} / "
        f"{result['eval_falls_learned']} in naive / learned evaluation"
    )
    print(f"simulation     {result['strides_per_s']:.0f} strides/s while learning")
    if "agent_file" in result:
        print(f"agent written to {result['agent_file']}")
