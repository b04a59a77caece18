"""Tuners by name, user tuners by entry point, their parameters checked before anything runs.

A protocol (or a script) names a tuner either by its registered name (:data:`BUILTIN_TUNERS`) or
by an entry point ``"package.module:ClassName"`` of any class with the :class:`Tuner` methods
(usually a subclass of :class:`~learning.tuners.base.AskTellTuner`). :func:`resolve_tuner` finds
the class (importing only what is used: ``bayes_opt`` and ``stable_baselines3`` stay unimported
unless named), :func:`check_params` checks a parameter mapping against the class's keyword
parameters and by building one instance, and :func:`build_tuner` builds the tuner of one job
from a :class:`TunerContext` (what the protocol's ``learning`` and ``outcome`` blocks and the
job's seed fix) and the parameters. Every failure is an :class:`~infra.errors.InputError` naming
the field (``name``, ``entry_point``, ``params.<name>``).
"""

from __future__ import annotations

import contextlib
import difflib
import importlib
import inspect
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from kneestudy.infra.errors import InputError
from kneestudy.infra.messages import describe_exception
from kneestudy.learning.tuners.base import TUNER_METHODS, is_tuner_class

__all__ = [
    "BUILTIN_TUNERS",
    "CONTEXT_PARAMETERS",
    "TunerContext",
    "build_tuner",
    "check_params",
    "resolve_tuner",
    "tuner_parameters",
    "user_code",
]

#: Registered tuners: name -> entry point (imported on first use).
BUILTIN_TUNERS: Mapping[str, str] = {
    "harmonic_q": "kneestudy.learning.agent:HarmonicQAgent",
    "naive": "kneestudy.learning.tuners.simple:NaiveTuner",
    "fixed": "kneestudy.learning.tuners.simple:FixedTuner",
    "best_fixed": "kneestudy.learning.tuners.oracle:BestFixedTuner",
    "cmaes": "kneestudy.learning.tuners.cmaes:CMAESTuner",
    "bayesopt": "kneestudy.learning.tuners.bayesopt:BayesOptTuner",
    "expert_rules": "kneestudy.learning.tuners.expert_rules:ExpertRulesTuner",
    "sb3": "kneestudy.learning.tuners.sb3:SB3Tuner",
}

#: Keyword arguments the job sets from the protocol (a tuner's ``params`` may not).
CONTEXT_PARAMETERS: tuple[str, ...] = (
    "phases",
    "batch_size",
    "n_harmonics",
    "target_deg",
    "random_state",
)
#: HarmonicQAgent keywords that are not plain data (set in Python only).
_NOT_PLAIN = ("action_bounds", "safety", "warm_start", "walker_factory")


@dataclass(frozen=True, slots=True)
class TunerContext:
    """What a job fixes for every tuner it builds.

    Attributes:
        phases: the tuned phases (``learning.phases``).
        batch_size: strides per learning batch (``learning.batch_size``).
        representation: ``fourier`` or ``time`` (``learning.representation``; a tuner's
            ``params`` may override it).
        n_harmonics: ``N`` of the Fourier state.
        target_deg: the target curve, shape ``(101,)``, deg (None: the normative curve).
        random_state: the job's seed for the tuner.
        harmonic_q: further ``HarmonicQAgent`` keywords from the ``learning`` block (γ, η, ...).
    """

    phases: Sequence[str] = ("swe",)
    batch_size: int = 100
    representation: str = "fourier"
    n_harmonics: int = 6
    target_deg: ArrayLike | None = None
    random_state: int | np.random.SeedSequence | None = None
    harmonic_q: Mapping[str, Any] = field(default_factory=dict)

    def common(self) -> dict[str, Any]:
        """The keywords every tuner is built with."""
        return {
            "phases": tuple(self.phases),
            "batch_size": self.batch_size,
            "representation": self.representation,
            "n_harmonics": self.n_harmonics,
            "target_deg": self.target_deg,
            "random_state": self.random_state,
        }


@contextlib.contextmanager
def _search_path(folder: str | Path | None) -> Iterator[None]:
    """``folder`` first on ``sys.path`` for the import (a module beside the protocol file)."""
    if folder is None:
        yield
        return
    entry = str(Path(folder).resolve())
    sys.path.insert(0, entry)
    try:
        yield
    finally:
        with contextlib.suppress(ValueError):
            sys.path.remove(entry)


def _forget_shadowed(module_name: str, search_path: str | Path | None) -> None:
    """Drop a cached module that another folder's file of the same name would shadow.

    Two protocols in different folders may each have a ``user_tuner.py`` beside them; in one
    process (the Python API, a test session) the second would otherwise get the first's module
    from ``sys.modules``, and run and hash the wrong tuner.
    """
    if search_path is None:
        return
    top = module_name.split(".")[0]
    folder = Path(search_path).resolve()
    files = (folder / f"{top}.py", folder / top / "__init__.py")
    local = [path for path in files if path.is_file()]
    cached = sys.modules.get(top)
    if not local or cached is None:
        return
    cached_file = getattr(cached, "__file__", None)
    if cached_file is not None and Path(cached_file).resolve() in {p.resolve() for p in local}:
        return
    for name in [n for n in sys.modules if n == top or n.startswith(f"{top}.")]:
        del sys.modules[name]
    importlib.invalidate_caches()


def _import(entry_point: str, field_name: str, search_path: str | Path | None) -> Any:
    module_name, sep, attribute = entry_point.partition(":")
    if not sep or not module_name or not attribute:
        raise InputError(
            f"must be 'package.module:ClassName', got {entry_point!r}", field=field_name
        )
    with _search_path(search_path):
        _forget_shadowed(module_name, search_path)
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as error:
            missing = error.name or module_name
            if module_name == missing or module_name.startswith(missing + "."):
                message = f"{entry_point!r}: no module named {missing!r}"
            else:
                message = f"{entry_point!r}: importing {module_name} failed: {error}"
            raise InputError(message, field=field_name) from None
        except Exception as error:
            raise InputError(
                f"{entry_point!r}: importing {module_name} raised {describe_exception(error)}",
                field=field_name,
            ) from None
    target: Any = module
    for part in attribute.split("."):
        if not hasattr(target, part):
            raise InputError(
                f"{entry_point!r}: module {module_name} has no attribute {attribute!r}",
                field=field_name,
            )
        target = getattr(target, part)
    return target


@contextlib.contextmanager
def user_code(
    entry_point: str | None, make_error: Callable[[str], Exception] | None = None
) -> Iterator[None]:
    """Hold a user's tuner at arm's length: whatever its code raises becomes one error.

    Importing, inspecting, instantiating or checking a tuner from an ``entry_point`` runs the
    user's code, which may raise anything: an ``Exception``, a ``RecursionError``, a
    ``GeneratorExit`` or a ``SystemExit`` from a module that calls ``sys.exit``. Inside this
    context each one (but ``KeyboardInterrupt``, which stays the user's, and the toolkit's own
    :class:`InputError`) becomes one error naming the entry point and the exception. It cannot
    stop user code that hangs or exhausts memory; a run's jobs still meet the user's code when
    they walk, and a job's failure is recorded as a discontinuation, not a crash.

    Args:
        entry_point: the block's ``entry_point`` (``None``: a built-in tuner, nothing held).
        make_error: builds the error from its message (e.g. one located at the protocol's
            ``entry_point`` field); default :class:`InputError` at field ``entry_point``.
    """
    if entry_point is None:
        yield
        return
    try:
        yield
    except (InputError, KeyboardInterrupt):
        raise
    except BaseException as error:
        message = f"{entry_point!r}: the tuner's code raised {describe_exception(error)}"
        raise (
            make_error(message) if make_error else InputError(message, field="entry_point")
        ) from None


def resolve_tuner(
    name: str | None = None,
    entry_point: str | None = None,
    *,
    search_path: str | Path | None = None,
) -> type:
    """The tuner class a name or an entry point gives.

    Args:
        name: a registered name (:data:`BUILTIN_TUNERS`).
        entry_point: ``"package.module:ClassName"`` (excludes ``name``).
        search_path: a folder searched first for the entry point's module.

    Raises:
        InputError: both or neither given, an unknown name (with a did-you-mean), a module or
            attribute that does not exist, or a class without the tuner methods.
    """
    if name is not None and entry_point is not None:
        raise InputError("give a tuner 'name' or an 'entry_point', not both", field="entry_point")
    if entry_point is None:
        name = "harmonic_q" if name is None else name
        if name not in BUILTIN_TUNERS:
            close = difflib.get_close_matches(str(name), list(BUILTIN_TUNERS), n=1, cutoff=0.6)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise InputError(
                f"must be one of {', '.join(BUILTIN_TUNERS)}, got {name!r}{hint}", field="name"
            )
        try:
            return _import(BUILTIN_TUNERS[name], "name", None)
        except InputError as error:
            raise InputError(
                f"tuner {name!r} is unavailable: {error.message}", field="name"
            ) from None
    if not isinstance(entry_point, str):
        raise InputError(
            f"must be text 'package.module:ClassName', got {entry_point!r}", field="entry_point"
        )
    cls = _import(entry_point, "entry_point", search_path)
    if not is_tuner_class(cls):
        missing = [m for m in TUNER_METHODS if not callable(getattr(cls, m, None))]
        what = "is not a class" if not inspect.isclass(cls) else f"lacks {', '.join(missing)}"
        raise InputError(
            f"{entry_point!r} is not a tuner: it {what} "
            "(subclass kneestudy.learning.tuners.AskTellTuner)",
            field="entry_point",
        )
    return cls


def _is_harmonic_q(cls: type) -> bool:
    from kneestudy.learning.agent import HarmonicQAgent

    return issubclass(cls, HarmonicQAgent)


def tuner_parameters(cls: type) -> dict[str, Any]:
    """The keyword parameters a protocol may set for ``cls``, with their defaults.

    For an :class:`AskTellTuner` subclass: the keyword-only parameters of every ``__init__`` up
    its class tree, less :data:`CONTEXT_PARAMETERS`; for another class, its ``__init__``'s.
    """
    params: dict[str, Any] = {}
    for klass in reversed(cls.__mro__):
        init = klass.__dict__.get("__init__")
        if init is None or klass is object:
            continue
        for pname, parameter in inspect.signature(init).parameters.items():
            if pname == "self" or parameter.kind in (
                parameter.VAR_KEYWORD,
                parameter.VAR_POSITIONAL,
            ):
                continue
            params[pname] = None if parameter.default is parameter.empty else parameter.default
    for pname in (*CONTEXT_PARAMETERS, *_NOT_PLAIN):
        params.pop(pname, None)
    return params


def check_params(
    cls: type, params: Mapping[str, Any] | None, context: TunerContext | None = None
) -> None:
    """Check ``params`` for ``cls``: known names, then values (by building one tuner).

    Raises:
        InputError: an unknown parameter (``params.<name>``, with a did-you-mean), a parameter
            the protocol sets, or a value the class refuses.
    """
    given = dict(params or {})
    allowed = tuner_parameters(cls)
    for pname in given:
        if not isinstance(pname, str):
            raise InputError(f"has a key {pname!r}; expected parameter names", field="params")
        if pname in CONTEXT_PARAMETERS:
            raise InputError(
                f"is set by the protocol (learning.{pname} / the job's seed), not by the tuner's "
                "params",
                field=f"params.{pname}",
            )
        if pname not in allowed:
            close = difflib.get_close_matches(pname, list(allowed), n=1, cutoff=0.6)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            takes = ", ".join(allowed) if allowed else "none"
            raise InputError(
                f"is not a parameter of tuner {cls.__name__} (it takes: {takes}){hint}",
                field=f"params.{pname}",
            )
    available = getattr(cls, "check_available", None)
    if callable(available):
        try:
            available()
        except ModuleNotFoundError as error:
            raise InputError(str(error), field="name") from None
    build_tuner(cls, given, context or TunerContext(), check=True)


def build_tuner(
    cls: type, params: Mapping[str, Any] | None, context: TunerContext, *, check: bool = False
) -> Any:
    """A tuner of class ``cls`` for one job.

    ``HarmonicQAgent`` is built with the context, its ``harmonic_q`` keywords and ``params``;
    any other class with ``cls(**context.common(), **params)``.

    Raises:
        InputError: a value the class refuses (``params.<field>``).
    """
    given = dict(params or {})
    kwargs = {**context.common(), **given}
    try:
        if _is_harmonic_q(cls):
            agent = cls(**{**context.harmonic_q, **kwargs})
            if check:
                agent._validate()
            return agent
        return cls(**kwargs)
    except InputError as error:
        where = f"params.{error.field}" if error.field else "params"
        raise InputError(error.message, field=where) from None
    except (TypeError, ValueError) as error:
        raise InputError(
            f"{cls.__name__} refused its parameters: {describe_exception(error, typed=False)}",
            field="params",
        ) from None
