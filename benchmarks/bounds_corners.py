"""Is every corner of a phase's box walkable? The measurement behind the bounds' safety notes.

For each stance phase and each side of its equilibrium bound, the prosthetic knee walks every
(stiffness, damping) corner of ``gait.scaled_bounds`` in that phase (the other phases naive) on
the three test bodies (1.50 m / 45 kg, 1.75 m / 75 kg, 2.00 m / 130 kg), ``--strides`` strides
each on walker seed 0, and prints the falls and the largest mean stance flexion (0-45 % of the
cycle). ``gait/data/knee_parameter_bounds.csv`` quotes these numbers in its notes.

Run: ``python benchmarks/bounds_corners.py [--strides 30] [--workers 2]`` (about 5 CPU-minutes).
"""

from __future__ import annotations

import argparse
import itertools
from concurrent.futures import ProcessPoolExecutor

import numpy as np

#: (height m, mass kg) of the three test bodies.
BODIES: tuple[tuple[float, float], ...] = ((1.50, 45.0), (1.75, 75.0), (2.00, 130.0))
#: The phases whose equilibrium bounds carry a measured safety note.
PHASES: tuple[str, ...] = ("stf", "ste")
#: Last % of the cycle counted as stance for the stance-flexion figure.
STANCE_END_PCT = 45


def walk_corner(
    body: tuple[float, float],
    phase: str,
    equilibrium_side: str,
    corner: tuple[str, str],
    strides: int,
) -> dict:
    """Falls and mean stance flexion of one corner on one body.

    Args:
        body: (height m, mass kg).
        phase: the knee phase set to the corner.
        equilibrium_side, corner: "low" or "high" for theta_e, and for (K, B).
        strides: strides walked.
    """
    from dataclasses import replace

    from kneestudy.cohort import Subject
    from kneestudy.gait import Walker, scaled_bounds

    subject = Subject.from_anthropometry(body[0], body[1], "male")
    walker = Walker(subject, seed=0)
    low, high = scaled_bounds(walker.body.mass_kg)[phase]
    side = {"low": low, "high": high}
    knee = replace(
        side[corner[0]],
        equilibrium_deg=side[equilibrium_side].equilibrium_deg,
        damping_nms_per_rad=side[corner[1]].damping_nms_per_rad,
    )
    records = walker.walk(strides, {phase: knee})
    ok = [r for r in records if not r.fell]
    stance = (
        float(np.mean([r.prosthetic_knee_deg for r in ok], axis=0)[: STANCE_END_PCT + 1].max())
        if ok
        else float("nan")
    )
    return {
        "body": f"{body[0]:.2f}/{body[1]:.0f}",
        "phase": phase,
        "equilibrium_deg": knee.equilibrium_deg,
        "corner": f"K {corner[0]}, B {corner[1]}",
        "falls": sum(r.fell for r in records),
        "stance_flexion_deg": stance,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strides", type=int, default=30)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    jobs = [
        (body, phase, eq_side, corner, args.strides)
        for phase in PHASES
        for eq_side in ("low", "high")
        for corner in itertools.product(("low", "high"), repeat=2)
        for body in BODIES
    ]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(walk_corner, *zip(*jobs, strict=True)))
    for phase, eq_side in itertools.product(PHASES, ("low", "high")):
        group = [
            r for r, job in zip(rows, jobs, strict=True) if job[1] == phase and job[2] == eq_side
        ]
        eq = group[0]["equilibrium_deg"]
        falls = [r["falls"] for r in group]
        print(
            f"{phase} theta_e {eq:g} deg: falls per corner and body max {max(falls)} of "
            f"{args.strides} (total {sum(falls)} in {len(group)} walks); mean stance flexion "
            f"up to {max(r['stance_flexion_deg'] for r in group):.1f} deg"
        )
        for r in group:
            print(
                f"  {r['body']:>8} {r['corner']}: {r['falls']} falls, "
                f"stance flexion {r['stance_flexion_deg']:.1f} deg"
            )


if __name__ == "__main__":
    main()
