"""Saving and loading a :class:`learning.agent.HarmonicQAgent`: plain arrays and JSON, no pickle.

One ``.npz`` file holds the parameters, the Q weights, the dataset, both logs, the counters, the
safe-exploration state and the exploration stream's state, so a loaded agent acts identically and,
with ``warm_start``, continues learning where the saved one stopped. Files of format 1 (before safe
exploration and the held-out metric) are still read: their agents learned without safety, and
their ``delta_be_pct`` was eq. (18), now ``delta_be_paper_pct_``. Files of formats 1 and 2 of a
time-representation agent hold transitions priced with the earlier extrema cost weights; they are
re-priced on loading (their Q weights are kept until the next fit). The metadata is strict JSON
from format 4 on: a NaN (a held-out ΔBE before the second batch, say) is written as ``null`` and
listed under ``nonfinite``, as in job files, and a ``NaN`` token is refused. From format 5 on the
file holds the running sums the fit learns from (:class:`learning.moments.BellmanMoments`), so a
warm start continues bit for bit; for older files they are summed again from the dataset.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from kneestudy.gait.cycle import CYCLE_POINTS
from kneestudy.gait.prosthesis import PHASES, KneeImpedance
from kneestudy.infra import jsontext
from kneestudy.infra.errors import InputError
from kneestudy.learning.actions import ActionScaling, check_phases
from kneestudy.learning.moments import BellmanMoments
from kneestudy.learning.qfunction import LinearQ
from kneestudy.learning.safety import SafetyRule, SafetyState

__all__ = ["DATA_KEYS", "FILE_FORMAT", "load_agent", "save_agent"]

#: Version of the files :func:`save_agent` writes (1: before safe exploration and the held-out
#: metric; 2: before the time-domain cost weights were calibrated on naive stride-to-stride
#: variances; 3: before the metadata was strict JSON, with ``NaN`` tokens; 4: before the fit's
#: running sums were saved; all still read).
FILE_FORMAT = 5
_READABLE_FORMATS = (1, 2, 3, 4, 5)
#: The agent's dataset arrays, in transition order ``(s, u, g, s⁺, terminal)``.
DATA_KEYS: tuple[str, ...] = ("states", "actions", "costs", "next_states", "terminal")


def _params_to_json(agent: Any) -> dict[str, Any]:
    params = agent.get_params()
    params["phases"] = list(check_phases(agent.phases))
    for key in ("r_u", "target_deg"):
        if params[key] is not None:
            params[key] = np.asarray(params[key], dtype=np.float64).tolist()
    if params["action_bounds"] is not None:
        params["action_bounds"] = [
            np.asarray(b, dtype=np.float64).tolist() for b in params["action_bounds"]
        ]
    seed = params["random_state"]
    if isinstance(seed, np.random.SeedSequence):
        params["random_state"] = {
            "entropy": seed.entropy,
            "spawn_key": list(seed.spawn_key),
        }
    elif seed is not None:
        params["random_state"] = int(seed)
    for key in ("n_harmonics", "batch_size", "target_samples", "n_gradient_steps"):
        params[key] = int(params[key])
    params["warmup_strides"] = int(params["warmup_strides"])
    for key in ("gamma", "learning_rate", "momentum", "exploration_sd", "fall_cost"):
        params[key] = float(params[key])
    params["warm_start"] = bool(params["warm_start"])
    if agent.safety is not None:
        params["safety"] = {
            name: float(getattr(agent.safety, name)) for name in SafetyRule.__slots__
        }
    return params


def _params_from_json(params: dict[str, Any]) -> dict[str, Any]:
    params = dict(params)
    params["phases"] = tuple(params["phases"])
    if isinstance(params.get("r_u"), list):
        params["r_u"] = np.asarray(params["r_u"])
    if params.get("target_deg") is not None:
        params["target_deg"] = np.asarray(params["target_deg"])
    if params.get("action_bounds") is not None:
        params["action_bounds"] = tuple(np.asarray(b) for b in params["action_bounds"])
    seed = params.get("random_state")
    if isinstance(seed, dict):
        sequence = np.random.SeedSequence(seed["entropy"], spawn_key=tuple(seed["spawn_key"]))
        params["random_state"] = sequence
    # Files of format 1 predate safe exploration: their agents learned without it.
    safety = params.get("safety")
    params["safety"] = SafetyRule(**safety) if safety is not None else None
    return params


def save_agent(agent: Any, path: str | Path) -> Path:
    """Write ``agent`` (a ``HarmonicQAgent``) to ``path`` (``.npz`` appended if missing).

    The file holds the parameters, the Q weights, the dataset, both logs, the counters and the
    exploration stream's state, as plain arrays and one JSON string (no pickle), so
    :meth:`load` restores identical actions and, with ``warm_start``, the learner itagent.

    Returns:
        The path written.
    """
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    metadata: dict[str, Any] = {
        "format": FILE_FORMAT,
        "type": "HarmonicQAgent",
        "params": _params_to_json(agent),
        "fitted": None,
    }
    arrays: dict[str, np.ndarray] = {}
    if hasattr(agent, "q_"):
        metadata["fitted"] = {
            "q": agent.q_.to_dict(),
            "mass_kg": float(agent.scaling_.mass_kg) if hasattr(agent, "scaling_") else None,
            "iteration_log": agent.iteration_log_,
            "be_initial": agent.be_initial_,
            "be_final": agent.be_final_,
            "delta_be_paper_pct": agent.delta_be_paper_pct_,
            "delta_be_pct": agent.delta_be_pct_,
            "be_heldout": agent.be_heldout_,
            "be_no_control_heldout": agent.be_no_control_heldout_,
            "safety_evidence_strides": agent.safety_state_.evidence_strides,
            "safety_anchor": agent.safety_state_.anchor.tolist(),
            "iterations_to_convergence": agent.iterations_to_convergence_,
            "n_iterations": agent.n_iterations_,
            "n_strides_seen": agent.n_strides_seen_,
            "n_warmup_strides": agent.n_warmup_strides_,
            "n_falls": agent.n_falls_,
            "rng_state": agent._rng.bit_generator.state,
        }
        for key in DATA_KEYS:
            arrays[f"data_{key}"] = agent._data[key]
        for key, value in agent._moments.to_arrays().items():
            arrays[f"moments_{key}"] = value
        arrays.update(_log_to_arrays(agent.stride_log_, agent.q_))
    elif hasattr(agent, "scaling_"):
        metadata["mass_kg"] = float(agent.scaling_.mass_kg)
    # Strict JSON: a NaN (a held-out ΔBE before the second batch, say) is written as null and
    # listed under "nonfinite", as in job files.
    strict, nonfinite = jsontext.split_nonfinite(metadata)
    arrays["metadata"] = np.array(json.dumps({**strict, "nonfinite": nonfinite}, allow_nan=False))
    with path.open("wb") as handle:
        np.savez_compressed(handle, **arrays)
    return path


def load_agent(
    cls: type,
    path: str | Path,
    *,
    warm_start: bool | None = None,
    random_state: int | np.random.SeedSequence | None = None,
) -> Any:
    """Read an agent written by :func:`save_agent` (``HarmonicQAgent.load``).

    Without ``random_state`` the exploration stream continues exactly where the saved agent
    left it, so every agent loaded from one file draws the same exploration noise when it is
    fitted. To give each continuation its own noise (for instance each test subject of a
    pretraining study), pass ``random_state``: it replaces the saved ``random_state``
    parameter and the exploration generator is rebuilt from it, as the constructor's is
    (``default_rng`` of the first child of ``SeedSequence(random_state)``). A loaded,
    reseeded agent therefore draws the same noise as a fresh ``HarmonicQAgent`` with the same
    ``random_state``, and loading twice with one seed gives identical runs. Weights, dataset
    and logs are restored either way.

    Args:
        path: the ``.npz`` file.
        warm_start: override the saved ``warm_start`` parameter (True: a later :meth:`fit`
            continues from the saved learner).
        random_state: reseed the exploration noise: an int >= 0 or a
            ``numpy.random.SeedSequence`` (not consumed); None keeps the saved stream.

    Returns:
        The agent, with every fitted attribute restored.

    Raises:
        InputError: if the file is missing or is not an agent file, or for a bad
            ``random_state``.
    """
    if random_state is not None and not isinstance(random_state, np.random.SeedSequence):
        if (
            isinstance(random_state, bool)
            or not isinstance(random_state, int | np.integer)
            or random_state < 0
        ):
            raise InputError(
                f"must be an integer >= 0 or a numpy.random.SeedSequence, got {random_state!r}",
                field="random_state",
            )
        random_state = int(random_state)
    path = Path(path)
    if not path.exists():
        raise InputError("no such file", source=str(path))
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {key: archive[key] for key in archive.files}
        metadata = _read_metadata(str(arrays["metadata"]))
    except (OSError, ValueError, KeyError, TypeError, IndexError) as error:
        raise InputError(f"is not a HarmonicQAgent file ({error})", source=str(path)) from None
    file_format = metadata.get("format")
    agent = cls(**_params_from_json(metadata["params"]))
    if warm_start is not None:
        agent.warm_start = bool(warm_start)
    if random_state is not None:
        agent.random_state = random_state
    fitted = metadata.get("fitted")
    nan = float("nan")
    mass = fitted.get("mass_kg") if fitted else metadata.get("mass_kg")
    if fitted:
        representation, low, high = agent._validate()
        agent.representation_ = representation
        agent._low, agent._high = low, high
        agent.q_ = LinearQ.from_dict(fitted["q"])
        agent._data = {key: arrays[f"data_{key}"] for key in DATA_KEYS}
        if file_format < 3 and representation.kind == "time":
            # Its transitions were priced with the earlier R_s: re-price them (g(s, u) of the
            # stored state and action; a fall keeps its fixed cost), so that a warm start
            # learns on one scale.
            live = ~agent._data["terminal"].astype(bool)
            costs = agent._data["costs"].copy()
            if live.any():
                costs[live] = representation.cost(
                    agent._data["states"][live], agent._data["actions"][live]
                )
            agent._data["costs"] = costs
        agent._moments = _moments(arrays, agent._data, representation, file_format, path)
        agent.stride_log_ = _log_from_arrays(arrays)
        agent.iteration_log_ = fitted["iteration_log"]
        agent.be_initial_ = fitted["be_initial"]
        agent.be_final_ = fitted["be_final"]
        if file_format == 1:  # its "delta_be_pct" was eq. 18; it had no held-out metric
            agent.delta_be_paper_pct_ = fitted["delta_be_pct"]
            fitted = {**fitted, "delta_be_pct": nan, "be_heldout": nan}
            fitted.update(be_no_control_heldout=nan, safety_evidence_strides=0.0)
            fitted["safety_anchor"] = [0.0] * representation.action_dim
        else:
            agent.delta_be_paper_pct_ = fitted["delta_be_paper_pct"]
        agent.delta_be_pct_ = fitted["delta_be_pct"]
        agent.be_heldout_ = fitted["be_heldout"]
        agent.be_no_control_heldout_ = fitted["be_no_control_heldout"]
        agent.safety_state_ = SafetyState(
            float(fitted["safety_evidence_strides"]),
            np.asarray(fitted["safety_anchor"], dtype=np.float64),
        )
        agent.iterations_to_convergence_ = fitted["iterations_to_convergence"]
        agent.n_iterations_ = fitted["n_iterations"]
        agent.n_strides_seen_ = fitted["n_strides_seen"]
        agent.n_warmup_strides_ = fitted["n_warmup_strides"]
        agent.n_falls_ = fitted["n_falls"]
        if random_state is None:
            agent._rng = np.random.default_rng()
            agent._rng.bit_generator.state = fitted["rng_state"]
        else:
            agent._rng = np.random.default_rng(agent._exploration_seed())
        agent._walker, agent._state = None, None
        agent._resumable = agent.warm_start
    if mass is not None:
        agent.scaling_ = ActionScaling(check_phases(agent.phases), mass)
    return agent


def _moments(
    arrays: Mapping[str, np.ndarray],
    data: Mapping[str, np.ndarray],
    representation: Any,
    file_format: int,
    path: Path,
) -> BellmanMoments:
    """The fit's running sums as saved (format 5 on), else summed again from the dataset."""
    n, m = representation.state_dim, representation.action_dim
    if file_format < 5:
        return BellmanMoments.of(*(data[key] for key in DATA_KEYS[:4]), terminal=data["terminal"])
    saved = {
        key.removeprefix("moments_"): value
        for key, value in arrays.items()
        if key.startswith("moments_")
    }
    try:
        moments = BellmanMoments.from_arrays(saved, n, m)
    except KeyError as error:
        raise InputError(f"is not a HarmonicQAgent file (no {error})", source=str(path)) from None
    except InputError as error:
        raise InputError(f"is not a HarmonicQAgent file ({error})", source=str(path)) from None
    if moments.n_transitions != data["costs"].shape[0]:
        raise InputError(
            f"is not a HarmonicQAgent file (its sums hold {moments.n_transitions} transitions, "
            f"its dataset {data['costs'].shape[0]})",
            source=str(path),
        )
    return moments


def _read_metadata(text: str) -> dict[str, Any]:
    """The metadata of an agent file, its non-finite floats restored.

    Format 4 is strict JSON (``NaN``/``Infinity`` tokens refused); formats 1-3 held ``NaN``
    tokens and are read as they were written. Integers are not bounded: the exploration
    stream's state and a ``SeedSequence`` entropy are 128-bit.

    Raises:
        ValueError: not JSON of a readable format, or a bad ``nonfinite`` list.
    """
    try:
        try:
            metadata = json.loads(text, parse_constant=jsontext.refuse_constant)
        except ValueError:
            metadata = json.loads(text)
            if not isinstance(metadata, dict) or metadata.get("format") not in (1, 2, 3):
                raise
    except RecursionError:
        raise ValueError("nests too deep") from None
    if (
        not isinstance(metadata, dict)
        or metadata.get("type") != "HarmonicQAgent"
        or metadata.get("format") not in _READABLE_FORMATS
    ):
        readable = " or ".join(map(str, _READABLE_FORMATS))
        raise ValueError(f"not of format {readable}")
    if metadata["format"] >= 4:
        nonfinite = metadata.pop("nonfinite", None)
        if not isinstance(nonfinite, list):
            raise ValueError("no nonfinite list")
        jsontext.restore_nonfinite(metadata, nonfinite)
    return metadata


def _log_to_arrays(log: list[dict[str, Any]], model: LinearQ) -> dict[str, np.ndarray]:
    """Column arrays of a stride log (``knee`` as ``(S, 4, 3)`` in ``gait.PHASES`` order)."""
    n, m = model.state_dim, model.action_dim
    knee = np.array(
        [
            [
                [
                    e["knee"][p].stiffness_nm_per_rad,
                    e["knee"][p].equilibrium_deg,
                    e["knee"][p].damping_nms_per_rad,
                ]
                for p in PHASES
            ]
            for e in log
        ]
    ).reshape(len(log), len(PHASES), 3)
    columns = {
        "log_stride": np.array([e["stride"] for e in log], dtype=np.int64),
        "log_knee_rmse_deg": np.array([e["knee_rmse_deg"] for e in log], dtype=np.float64),
        "log_cost": np.array([e["cost"] for e in log], dtype=np.float64),
        "log_fell": np.array([e["fell"] for e in log], dtype=bool),
        "log_speed_m_s": np.array([e["speed_m_s"] for e in log], dtype=np.float64),
        "log_duration_s": np.array([e["duration_s"] for e in log], dtype=np.float64),
        "log_exploring": np.array([e["exploring"] for e in log], dtype=bool),
        "log_state": np.array([e["state"] for e in log], dtype=np.float64).reshape(len(log), n),
        "log_action": np.array([e["action"] for e in log], dtype=np.float64).reshape(len(log), m),
        "log_knee": knee,
        "log_curve_deg": np.array([e["curve_deg"] for e in log], dtype=np.float64).reshape(
            len(log), CYCLE_POINTS
        ),
    }
    return columns


def _log_from_arrays(arrays: Mapping[str, np.ndarray]) -> list[dict[str, Any]]:
    log = []
    for i in range(arrays["log_stride"].shape[0]):
        log.append(
            {
                "stride": int(arrays["log_stride"][i]),
                "knee_rmse_deg": float(arrays["log_knee_rmse_deg"][i]),
                "cost": float(arrays["log_cost"][i]),
                "fell": bool(arrays["log_fell"][i]),
                "speed_m_s": float(arrays["log_speed_m_s"][i]),
                "duration_s": float(arrays["log_duration_s"][i]),
                "exploring": bool(arrays["log_exploring"][i]),
                "state": arrays["log_state"][i].copy(),
                "action": arrays["log_action"][i].copy(),
                "knee": {
                    p: KneeImpedance(*(float(v) for v in arrays["log_knee"][i, j]))
                    for j, p in enumerate(PHASES)
                },
                "curve_deg": arrays["log_curve_deg"][i].copy(),
            }
        )
    return log
