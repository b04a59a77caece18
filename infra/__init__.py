"""Project-wide infrastructure: the leaf every other package may import.

It imports only the standard library and PyYAML, never another package of the project, so any
layer (cohort, gait, learning, protocols, reports, the CLI) can use it without a cycle
(``tests/test_layers.py`` checks this).

Modules, one job each:

* :mod:`infra.errors` — :class:`~infra.errors.InputError`, the one bad-input error, which the
  CLI turns into one line and exit code 2.
* :mod:`infra.yamlfile` — read YAML while remembering the line of every field path
  (``parse_yaml``, ``load_yaml``, ``YamlDocument``, ``join_path``, ``line_of``).
* :mod:`infra.messages` — the shared phrasing of validation messages (``describe``,
  ``unknown_field_message``).
* :mod:`infra.validators` — ``require_*`` checks of one field for a dataclass's ``__post_init__``.
* :mod:`infra.build` — build validated frozen dataclasses from plain data (``build``) and back
  (``to_plain``).
* :mod:`infra.registry` — :class:`~infra.registry.Registry`, named entries built in at import or
  added at run time (the protocol kinds' three registries).
* :mod:`infra.criteria` — how the cohort's inclusion criteria read (label, unit, the words of an
  exclusion), shared by the cohort's summary and the report's CONSORT flow.
"""

if __name__ != "kneestudy.infra":  # one module, one name (pyproject.toml's package-dir)
    raise ImportError(f"import kneestudy.infra, not {__name__}: infra/ installs as kneestudy.infra")
