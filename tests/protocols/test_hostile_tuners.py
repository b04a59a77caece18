"""User tuners at arm's length: whatever a user's module raises while it is imported, inspected,
instantiated or checked, ``kneestudy validate`` (and so ``run``) gives one line naming the entry
point and the exception, exit 2, never a traceback."""

from __future__ import annotations

import textwrap
import uuid

import pytest

from kneestudy.cli import main

OK = """\
from kneestudy.learning.tuners import AskTellTuner


class Ok(AskTellTuner):
    def start(self):
        self.best = self.naive_action()

    def ask(self):
        return self.best

    def tell(self, action, result):
        pass

    def recommend(self):
        return self.best
"""

#: Module bodies (after ``OK``), and the exception each must be named by.
HOSTILE = {
    "import_raises": ('raise RuntimeError("boom on import")', "RuntimeError: boom on import"),
    "import_generator_exit": ('raise GeneratorExit("bye")', "GeneratorExit: bye"),
    "import_sys_exit": ("import sys\nsys.exit(3)", "SystemExit: 3"),
    "module_getattr": (
        'def __getattr__(name):\n    raise ValueError("no attributes")',
        "ValueError: no attributes",
    ),
    "metaclass": (
        textwrap.dedent(
            """\
            class Meta(type(Ok)):
                def __getattribute__(cls, name):
                    if name in ("fit", "evaluate", "ask"):
                        raise RuntimeError("the metaclass says no")
                    return super().__getattribute__(name)


            class T(Ok, metaclass=Meta):
                pass
            """
        ),
        "RuntimeError: the metaclass says no",
    ),
    "init_raises": (
        'class T(Ok):\n    def __init__(self, **kw):\n        raise KeyError("init")',
        "KeyError: 'init'",
    ),
    "init_generator_exit": (
        "class T(Ok):\n    def __init__(self, **kw):\n        raise GeneratorExit",
        "GeneratorExit",
    ),
    "init_recursion": (
        "class T(Ok):\n    def __init__(self, **kw):\n        self.__init__(**kw)",
        "RecursionError: maximum recursion depth exceeded",
    ),
    "hostile_str": (
        textwrap.dedent(
            """\
            class Odd(Exception):
                def __str__(self):
                    raise TypeError("no text either")


            class T(Ok):
                def __init__(self, **kw):
                    raise Odd
            """
        ),
        "Odd",
    ),
    "long_message": (
        "class T(Ok):\n"
        "    def __init__(self, **kw):\n"
        '        raise ValueError("x" * 10**6 + "\\nmore")',
        "T refused its parameters: " + "x" * 200 + "…",  # a ValueError: a refusal, bounded
    ),
}

PROTOCOL = """\
study: {{name: hostile, seed: 24}}
cohort: {{n: 2}}
learning: {{batch_size: 10, target_samples: 100}}
outcome: {{window_strides: 10}}
protocol:
  kind: tuner_comparison
  tuners:
    - {{name: naive}}
    - {{entry_point: "{entry_point}", params: {{strides_per_setting: 5}}}}
  reference: naive
  strides: 20
  eval_strides: 10
"""


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_a_hostile_user_tuner_is_one_line_naming_it(case, tmp_path, capsys):
    body, named = HOSTILE[case]
    module = f"hostile_{case}_{uuid.uuid4().hex[:8]}"  # never one already imported
    (tmp_path / f"{module}.py").write_text(OK + "\n\n" + body + "\n", encoding="utf-8")
    entry_point = f"{module}:T"
    path = tmp_path / "p.yaml"
    path.write_text(PROTOCOL.format(entry_point=entry_point), encoding="utf-8")
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"kneestudy validate: error: {path}:9: protocol.tuners[1].")
    assert named in err and len(err) < 600, err[:600]
    if "refused its parameters" not in named:  # user code's failures name the entry point
        assert f"entry_point '{entry_point}': " in err and " raised " in err, err


def test_a_keyboard_interrupt_in_user_code_stays_the_users(tmp_path, capsys):
    module = f"hostile_interrupt_{uuid.uuid4().hex[:8]}"
    (tmp_path / f"{module}.py").write_text("raise KeyboardInterrupt\n", encoding="utf-8")
    path = tmp_path / "p.yaml"
    path.write_text(PROTOCOL.format(entry_point=f"{module}:T"), encoding="utf-8")
    assert main(["validate", str(path)]) == 130  # the CLI's interrupt, not a tuner error
    assert capsys.readouterr().err == "kneestudy validate: interrupted\n"
