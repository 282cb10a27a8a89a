"""Progress for long work, on stderr (tqdm): shown on a terminal, quiet in logs and pipes, and
quiet everywhere when ``TACIT_QUIET`` is set."""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import TypeVar

T = TypeVar("T")


def progress(iterable: Iterable[T], desc: str, total: int | None = None) -> Iterator[T]:
    """Wrap ``iterable`` in a progress bar named ``desc`` on stderr."""
    from tqdm import tqdm

    yield from tqdm(
        iterable,
        desc=desc,
        total=total,
        disable=True if os.environ.get("TACIT_QUIET") else None,  # None: only on a TTY
        leave=False,
        dynamic_ncols=True,
        unit="it",
    )


@contextmanager
def quiet() -> Iterator[None]:
    """No progress bar while inside (``TACIT_QUIET`` set, then restored): the work of one task
    of a batch, whose own bars would overwrite the batch's."""
    old = os.environ.get("TACIT_QUIET")
    os.environ["TACIT_QUIET"] = "1"
    try:
        yield
    finally:
        if old is None:
            del os.environ["TACIT_QUIET"]
        else:
            os.environ["TACIT_QUIET"] = old
