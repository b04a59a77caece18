"""One BLAS thread for learning work: reproducible and, on small matrices, faster.

The agent's fits multiply ``(K, p)`` feature matrices of a few thousand rows; with two or more
BLAS threads the same fit ran 1.2-4.3 times slower on a 2-core machine (thread start-up dominates
at this size) and its floating-point summation order depends on the thread count, so results
differ between machines. The study runner pins BLAS for the same reason
(``protocols.jobs.run_job``); :func:`single_blas_thread` is the one way the learning layer does it.

The :class:`threadpoolctl.ThreadpoolController` is built once per process (scanning the loaded
libraries costs about 0.3 ms; entering its ``limit`` afterwards about 12 µs), so the limit can be
entered around every update or environment step.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from functools import cache

__all__ = ["single_blas_thread"]


@cache
def _controller():
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


@contextlib.contextmanager
def single_blas_thread() -> Iterator[None]:
    """Limit every loaded BLAS library to one thread inside the ``with`` block."""
    with _controller().limit(limits=1, user_api="blas"):
        yield
