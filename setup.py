"""Builds the optional compiled stride loop (``gait/_stride.c``) against MuJoCo's headers.

Everything else about the package is in ``pyproject.toml``. The extension is optional: without a
C compiler (or MuJoCo's headers) the install goes on, and walkers use the Python stride loop
(``gait/stride_loop.py`` says so in one line when a walker is built).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext


class OptionalBuildExt(build_ext):
    """Adds MuJoCo's include folder; a failed build is a warning, not a failed install."""

    def build_extension(self, ext: Extension) -> None:
        try:
            import mujoco  # a build requirement (pyproject.toml), so the headers match

            ext.include_dirs.append(os.path.join(os.path.dirname(mujoco.__file__), "include"))
            super().build_extension(ext)
        except Exception as error:  # any failure leaves the Python loop
            self.warn(f"kneestudy: the compiled stride loop was not built ({error})")


#: The Python reference the compiled loop mirrors; a change to either file after the build makes
#: walkers use the Python loop until kneestudy is reinstalled (gait/stride_loop.py).
REFERENCE_SOURCES = ("gait/controller.py", "gait/walker.py")


def reference_sha256() -> str:
    digest = hashlib.sha256()
    for name in REFERENCE_SOURCES:
        digest.update((Path(__file__).parent / name).read_bytes())
    return digest.hexdigest()


setup(
    ext_modules=[
        Extension(
            "kneestudy.gait._stride",
            sources=["gait/_stride.c"],
            # A fused multiply-add would round differently from the Python reference.
            extra_compile_args=["-O2", "-ffp-contract=off"],
            define_macros=[("KS_REFERENCE_SHA256", f'"{reference_sha256()}"')],
            optional=True,
        )
    ],
    cmdclass={"build_ext": OptionalBuildExt},
)
