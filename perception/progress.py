"""Progress for long work, on stderr (tqdm); quiet when ``TACIT_QUIET`` is set."""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")


def progress(iterable: Iterable[T], desc: str, total: int | None = None) -> Iterator[T]:
    """Wrap ``iterable`` in a progress bar named ``desc`` on stderr."""
    from tqdm import tqdm

    yield from tqdm(
        iterable,
        desc=desc,
        total=total,
        disable=bool(os.environ.get("TACIT_QUIET")),
        leave=False,
        dynamic_ncols=True,
        unit="it",
    )
