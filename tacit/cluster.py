"""Dask for the verbs that run many independent tasks (``tacit batch``, ``tacit tune``).

``dask_client(workers, scheduler)`` opens where the tasks run:

- ``workers == 0``: nowhere else; :func:`run_tasks` calls the task in this process (debugging,
  tests, and the reference "serial" results);
- neither flag: a ``distributed.LocalCluster`` on this machine, one single-threaded worker
  process per core (``os.cpu_count()``), bound to the loopback interface, without a dashboard;
- ``scheduler="tcp://host:port"``: an existing cluster (``dask scheduler`` / ``dask worker``).

The workers must import the same tacit code as this process: a LocalCluster's workers get this
code's folder at the front of ``PYTHONPATH``; the workers of an existing cluster are asked where
they import ``tacit`` from, and a mismatch (or no tacit at all) is refused with one line that
says how to start them. Tasks are module-level functions (pickled by reference) of plain data.
``run_tasks`` submits them all and yields each result as it finishes (``as_completed``), with a
progress bar over the tasks. The local cluster's workers are spawned processes: a script that
opens one must guard its entry point with ``if __name__ == "__main__":`` (``tacit`` does).
"""

from __future__ import annotations

import logging
import os
import re
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from tacit.core.errors import InputError
from tacit.core.progress import progress

LOOPBACK = "127.0.0.1"
CONNECT_TIMEOUT = "10s"  # to reach an existing scheduler
_ADDRESS = re.compile(r"^[a-z][a-z0-9+]*://[^\s/:]+(:\d+)?$|^[^\s/:]+:\d+$")


def code_root() -> str:
    """The folder this process imports the tacit packages from (the repository root)."""
    import tacit

    return str(Path(tacit.__file__).resolve().parent.parent)


def _worker_code_root() -> str | None:
    try:
        return code_root()
    except ImportError:
        return None


def peak_memory() -> float:
    """This process's peak resident memory [MB] (``getrusage``; Linux reports KiB)."""
    import resource
    import sys

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 1024.0 if sys.platform != "darwin" else peak / 2**20


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


@contextmanager
def _pythonpath(root: str) -> Iterator[None]:
    """``root`` first on ``PYTHONPATH`` while worker processes are spawned."""
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join([root] + ([old] if old else []))
    try:
        yield
    finally:
        if old is None:
            del os.environ["PYTHONPATH"]
        else:
            os.environ["PYTHONPATH"] = old


def check_flags(workers: int | None, scheduler: str | None) -> None:
    """``--workers`` / ``--scheduler`` as given; an ``InputError`` naming the flag otherwise."""
    if workers is not None and scheduler is not None:
        raise InputError("give --workers or --scheduler, not both", "--scheduler")
    if workers is not None and workers < 0:
        raise InputError(f"expected a non-negative number of workers, got {workers}", "--workers")
    if scheduler is not None and not _ADDRESS.match(scheduler):
        raise InputError(
            f"expected a scheduler address like tcp://127.0.0.1:8786, got {scheduler!r}",
            "--scheduler",
        )


@contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None) -> Iterator[Any]:
    """A ``distributed.Client`` (None for ``workers == 0``); closed, with its cluster, on exit.

    ``workers``: worker processes of the local cluster (default one per core); ``scheduler``:
    the address of an existing scheduler instead (then ``workers`` must be None).
    """
    check_flags(workers, scheduler)
    if workers == 0:
        yield None
        return
    from distributed import Client, LocalCluster

    root = code_root()
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError) as err:
            raise InputError(
                f"cannot reach the Dask scheduler at {scheduler} ({err})", "--scheduler"
            ) from err
        try:
            _check_workers(client, root, scheduler)
            yield client
        finally:
            client.close()
        return
    n = workers or default_workers()
    with _pythonpath(root):
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,  # the detectors are numpy code: processes, not threads
            processes=True,
            host=LOOPBACK,  # nothing listens beyond this machine
            dashboard_address=None,
            # the scheduler's HTTP routes (health, metrics) on a free loopback port, not :8787
            scheduler_kwargs={"dashboard": False, "dashboard_address": f"{LOOPBACK}:0"},
            silence_logs=logging.ERROR,
        )
    try:
        client = Client(cluster)
        try:
            _check_workers(client, root, None)
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def _check_workers(client: Any, root: str, scheduler: str | None) -> None:
    """Refuse workers that import tacit from somewhere else (or not at all)."""
    if scheduler is not None and not client.scheduler_info().get("workers"):
        try:
            client.wait_for_workers(1, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError) as err:
            raise InputError(
                f"the Dask scheduler at {scheduler} has no workers (start them with "
                f"`dask worker {scheduler}`)",
                "--scheduler",
            ) from err
    roots = client.run(_worker_code_root)
    wrong = {w: r for w, r in roots.items() if r != root}
    if wrong:
        worker, other = next(iter(wrong.items()))
        found = f"imports tacit from {other}" if other else "cannot import tacit"
        raise InputError(
            f"Dask worker {worker} {found}, this command from {root}: start the workers with "
            f"PYTHONPATH={root} (or from the same environment)",
            "--scheduler" if scheduler else "workers",
        )


def run_tasks(
    client: Any,
    task: Callable[..., Any],
    arguments: Sequence[tuple],
    desc: str,
) -> Iterator[tuple[int, Any, BaseException | None]]:
    """Run ``task(*arguments[i])`` for every i; yield ``(i, result, None)`` as each finishes.

    A task that raises (or whose worker died) yields ``(i, None, error)``; the others go on.
    ``client`` None runs the tasks here, one after the other, in order.
    """
    if client is None:
        for i, args in progress(enumerate(arguments), desc, total=len(arguments)):
            try:
                yield i, task(*args), None
            except Exception as err:  # noqa: BLE001 - reported per task, as on a cluster
                yield i, None, err
        return
    from distributed import as_completed

    futures = [client.submit(task, *args, pure=False) for args in arguments]
    index = {f.key: i for i, f in enumerate(futures)}
    try:
        for future in progress(as_completed(futures), desc, total=len(futures)):
            i = index[future.key]
            try:
                result = future.result()
            except Exception as err:  # noqa: BLE001 - a task's failure is that task's alone
                yield i, None, err
            else:
                yield i, result, None
            future.release()
    finally:
        client.cancel([f for f in futures if not f.done()])


def worker_memory(client: Any) -> dict[str, float]:
    """Peak resident memory [MB] of each worker process (of this process for None)."""
    if client is None:
        return {"local": peak_memory()}
    return {str(w): float(m) for w, m in sorted(client.run(peak_memory).items())}
