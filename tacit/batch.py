"""``tacit batch``: detect (evaluate, reconstruct) over many demonstrations, on Dask.

A dataset is a folder of demo folders (what ``tacit simulate`` writes: ``demo.csv`` or
``demo.npz``, optional ``scene.ply`` / ``surfaces.json``, optional ``labels.json``) or a list
file (one demo folder or demonstration file per line, relative to the list file; ``#``
comments). :func:`find_demos` reads either into :class:`DemoInputs`.

Each demo is one task, :func:`process_demo`, a pure function of the demo's files and the
options (plain data): it writes its outputs into ``OUT/<demo>/`` and, last, the record
``OUT/<demo>/result.json`` (status, error, counts, the input stamp, and the SHA-256 of every
output). The outputs are those of the single verbs, through the same functions:

- ``features.json``: :func:`tacit.steps.detect_demo`, byte for byte what
  ``tacit detect DEMO --scene SCENE [--config FILE] --out features.json`` writes;
- ``evaluation.json`` where ``labels.json`` exists: ``tacit evaluate --json`` of it;
- with ``reconstruct``: ``approved.json`` (the detections the truth approves,
  :func:`features.evaluate.truth_oracle`, or, with kind rules, those ``tacit approve
  --accept-kind/--reject-kind`` approves, labels or not), ``spec.json`` (``compile_file`` +
  ``save_spec``, as ``tacit compile``) and ``reconstruction/`` (``reconstruct_files``, as
  ``tacit reconstruct``, placed by ``base`` and ``grasp``, without replay.html and plots).

A demo is *current* when its record says ``ok`` and carries the stamp of this run: the SHA-256
of the demo's input files (bytes and paths), the options (detector configuration, scene name,
reconstruction settings, output folder) and the tacit source code that computes the outputs;
and every output the record lists still has the hash it had. Current demos are reused, all
others (new, changed, failed, incomplete) are run again.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from contextlib import AbstractContextManager, nullcontext
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from tacit.batch_summary import (  # noqa: F401 - the summary's names, as tacit.batch has them
    CSV_COLUMNS,
    FORMAT,
    VERSION,
    plot_f1,
    pooled_scores,
    read_summary,
    summarise,
    write_results_csv,
)
from tacit.core.errors import InputError
from tacit.core.fileio import write_json

# what makes a folder a demo folder, in this order (any source perception.readers takes)
DEMO_FILES = ("demo.csv", "demo.npz", "demo.bag", "demo.h5", "demo.hdf5")
DEFAULT_SCENES = ("scene.ply", "surfaces.json")  # tried in order without --scene-name
LABELS = "labels.json"
RECORD = "result.json"
FEATURES = "features.json"
EVALUATION = "evaluation.json"
APPROVED = "approved.json"
SPEC = "spec.json"
RECONSTRUCTION = "reconstruction"
RECONSTRUCTION_FILES = ("optimized.csv", "cloned.csv", "metrics.json")
EXIT_FAILED = 4  # the batch ran and wrote its summary, but at least one demo failed
EXIT_MISSED = 3  # every demo ran; a reconstruction missed an approved constraint (as reconstruct)
# the packages whose code decides the outputs (hashed into the stamp)
CODE_PACKAGES = ("core", "perception", "features", "tacit")
RECONSTRUCTION_PACKAGES = ("reconstruction", "robots")
CODE_SUFFIXES = (".py", ".json", ".toml", ".yaml")
_NAME = re.compile(r"^[^/\\\x00]+$")


@dataclass(frozen=True)
class DemoInputs:
    """One demonstration of a dataset: its name (the output folder) and its files."""

    name: str
    demo: str  # the demonstration file (absolute)
    scene: str | None = None  # point cloud or surfaces.json (absolute), if any
    labels: str | None = None  # ground truth (absolute), if any


@dataclass(frozen=True)
class BatchOptions:
    """What every task of a batch shares (plain data: it travels to the workers)."""

    config: Mapping[str, Any] = field(default_factory=dict)  # DetectionConfig.to_dict()
    reconstruct: bool = False
    robot: str = "panda"
    approve_kinds: tuple[str, ...] | None = None  # kinds the truth may approve (None: all)
    # the demo-source flags (--units, --columns, --topic, ...) as ReadOptions.to_parameters():
    # every demo is read with them, as `tacit detect` reads it with the same flags
    source: Mapping[str, Any] = field(default_factory=dict)
    infer_surfaces: bool = False  # as `tacit detect --infer-surfaces`
    # approval by rule (as `tacit approve --accept-kind/--reject-kind`) instead of the truth
    accept_kinds: tuple[str, ...] | None = None
    reject_kinds: tuple[str, ...] | None = None
    base: str | None = None  # as `tacit reconstruct --base`: x,y,z,qx,qy,qz,qw or auto
    grasp: str | None = None  # as `tacit reconstruct --grasp`: x,y,z,qx,qy,qz,qw or ee

    @property
    def by_rule(self) -> bool:
        """Approval by kind rules (no ground truth needed)."""
        return bool(self.accept_kinds or self.reject_kinds)

    def reader(self) -> Any:
        """The ``perception.readers.ReadOptions`` of ``source``."""
        from tacit.perception.readers import ReadOptions

        return ReadOptions.from_parameters(dict(self.source) or None, "reader flags")

    def to_dict(self) -> dict[str, Any]:
        doc = asdict(self)
        for key in ("approve_kinds", "accept_kinds", "reject_kinds"):
            doc[key] = None if getattr(self, key) is None else list(getattr(self, key))
        return doc


# ----------------------------------------------------------------------------- the dataset


def _natural(name: str) -> list:
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name)]


def _demo_file(folder: Path) -> Path | None:
    for name in DEMO_FILES:
        if (folder / name).is_file():
            return folder / name
    return None


def _scene(folder: Path, scene_name: str | None) -> str | None:
    for name in (scene_name,) if scene_name else DEFAULT_SCENES:
        if (folder / name).is_file():
            return str(folder / name)
    return None


def _folder_inputs(folder: Path, scene_name: str | None, name: str | None = None) -> DemoInputs:
    demo = _demo_file(folder)
    assert demo is not None
    labels = folder / LABELS
    return DemoInputs(
        name=name or folder.name,
        demo=str(demo),
        scene=_scene(folder, scene_name),
        labels=str(labels) if labels.is_file() else None,
    )


def find_demos(dataset: str | os.PathLike, scene_name: str | None = None) -> list[DemoInputs]:
    """The demos of a folder of demo folders (name order) or of a list file (line order).

    ``scene_name``: the scene file in each demo folder (default ``scene.ply``, else
    ``surfaces.json``); used where present. A recording on a list line (a file other than the
    ``DEMO_FILES``, which stand for their folder, or a ROS 2 bag folder) is a demo of its own,
    named after its stem, without scene or labels. Names must be unique. Bad input is an
    ``InputError`` naming the dataset (and the list line).
    """
    path = Path(dataset)
    if path.is_dir():
        demos = [
            _folder_inputs(sub.resolve(), scene_name)
            for sub in sorted(path.iterdir(), key=lambda p: _natural(p.name))
            if sub.is_dir() and _demo_file(sub) is not None
        ]
        if not demos:
            raise InputError(
                f"no demo folders (sub-folders with {' or '.join(DEMO_FILES)}) in this folder",
                str(path),
            )
        return demos
    if not path.is_file():
        raise InputError("no such folder or list file", str(path))
    from tacit.core.fileio import read_text

    demos, lines = [], {}
    for number, line in enumerate(read_text(path).splitlines(), start=1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        where = f"{path}:{number}"
        entry = Path(text)
        entry = (entry if entry.is_absolute() else path.parent / entry).resolve()
        if entry.is_file() and entry.name in DEMO_FILES:
            entry = entry.parent
        if entry.is_dir() and _demo_file(entry) is not None:
            inputs = _folder_inputs(entry, scene_name)
        elif entry.exists():  # a recording of its own: a file, or a ROS 2 bag folder
            from tacit.perception.readers import reader_for

            try:
                reader_for(entry)
            except InputError as err:
                raise InputError(
                    f"{text!r}: not a demo folder (no {', '.join(DEMO_FILES)}) nor a recording",
                    where,
                ) from err
            inputs = DemoInputs(name=entry.stem, demo=str(entry))
        else:
            raise InputError(f"{text!r}: no such demo folder or file", where)
        if inputs.name in lines:
            raise InputError(
                f"demo name {inputs.name!r} is already used on line {lines[inputs.name]}", where
            )
        lines[inputs.name] = number
        demos.append(inputs)
    if not demos:
        raise InputError("the list names no demos", str(path))
    return demos


# ----------------------------------------------------------------------------- the stamp


def _sha256(path: str | os.PathLike) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def code_hash(packages: Iterable[str]) -> str:
    """SHA-256 of the Python sources and packaged data of ``packages`` (their folders)."""
    from tacit.cluster import code_root

    root = Path(code_root())
    digest = hashlib.sha256()
    for package in packages:
        for file in sorted((root / package).rglob("*")):
            if file.suffix in CODE_SUFFIXES and "__pycache__" not in file.parts:
                digest.update(str(file.relative_to(root)).encode())
                digest.update(file.read_bytes())
    return digest.hexdigest()


def stamp(inputs: DemoInputs, options: BatchOptions, out_dir: str, code: str) -> str:
    """The hash that makes a demo's outputs current (see the module docstring)."""
    roles = {"demo": inputs.demo, "scene": inputs.scene, "labels": inputs.labels}
    files = {role: [path, _sha256(path)] for role, path in roles.items() if path}
    doc = {
        "version": VERSION,
        "inputs": files,
        "options": options.to_dict(),
        "out": str(Path(out_dir).resolve()),
        "code": code,
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def current_record(out_dir: str | os.PathLike, expected: str) -> dict | None:
    """The record of a finished, current demo in ``out_dir``; None when it must run again."""
    out_dir = Path(out_dir)
    try:
        record = json.loads((out_dir / RECORD).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("status") != "ok":
        return None
    if record.get("stamp") != expected:
        return None
    outputs = record.get("outputs")
    if not isinstance(outputs, dict) or FEATURES not in outputs:
        return None
    for name, digest in outputs.items():
        file = out_dir / name
        if not file.is_file() or _sha256(file) != digest:
            return None
    return record


# ----------------------------------------------------------------------------- one demo


def _remove_earlier_outputs(out_dir: Path) -> None:
    """Delete what an earlier batch run wrote here (as its record lists), and the record: only
    files batch writes, never others (``--out`` may be the dataset itself)."""
    known = {FEATURES, EVALUATION, APPROVED, SPEC} | {
        f"{RECONSTRUCTION}/{n}" for n in RECONSTRUCTION_FILES
    }
    try:
        record = json.loads((out_dir / RECORD).read_text(encoding="utf-8"))
        names = set(record.get("outputs") or ()) if isinstance(record, dict) else set()
    except (OSError, ValueError):
        names = set()
    for name in names & known:
        (out_dir / name).unlink(missing_ok=True)
    (out_dir / RECORD).unlink(missing_ok=True)


def _one_line(err: BaseException) -> str:
    from tacit.core.errors import TacitError

    text = " ".join(str(err).split()) or type(err).__name__
    if isinstance(err, InputError):
        return text
    if isinstance(err, TacitError):
        return f"internal error: {text}"
    return f"internal error: {type(err).__name__}: {text}"


def process_demo(
    inputs: DemoInputs, out_dir: str, options: Mapping[str, Any], stamp_: str
) -> dict[str, Any]:
    """Everything batch does for one demo (``_process_demo``), without progress bars of its
    own: the batch's bar (or its line per demo) says how far the batch is."""
    from tacit.core.progress import quiet

    with quiet():
        return _process_demo(inputs, out_dir, options, stamp_)


def _process_demo(
    inputs: DemoInputs, out_dir: str, options: Mapping[str, Any], stamp_: str
) -> dict[str, Any]:
    """Everything batch does for one demo; writes ``out_dir`` and returns the record.

    Never raises for a problem of the demo: a failure is the record's ``status: failed`` with a
    one-line ``error`` (``error_kind`` ``input`` for bad input, ``internal`` otherwise).
    The outputs an earlier run recorded are removed first, so nothing stale survives a failure.
    """
    from tacit.features.evaluate import to_json

    start = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _remove_earlier_outputs(out)
    opts = BatchOptions(**options)
    record: dict[str, Any] = {
        "format": f"{FORMAT}.result",
        "version": VERSION,
        "demo": inputs.name,
        "inputs": asdict(inputs),
        "status": "ok",
    }
    written: list[Path] = []
    try:
        from tacit.features.config import DetectionConfig
        from tacit.steps import detect_demo

        config = DetectionConfig.from_dict(dict(opts.config), "--config")
        notes: list[str] = []
        detection = detect_demo(
            inputs.demo,
            out / FEATURES,
            inputs.scene,
            config,
            reader=opts.reader(),
            note=notes.append,
            infer_surfaces=opts.infer_surfaces,
        )
        written.append(out / FEATURES)
        if notes:
            record["notes"] = notes
        counts: dict[str, int] = {}
        for f in detection.features:
            counts[f.kind] = counts.get(f.kind, 0) + 1
        record["features"] = len(detection.features)
        record["kinds"] = counts
        if inputs.labels:
            from tacit.features.evaluate import align_truth, evaluate, time_origin
            from tacit.features.io import FeatureSet, read_features

            # the features as written (rounded), exactly what `tacit evaluate` reads back
            written_set = FeatureSet.from_dict(detection.document, str(out / FEATURES))
            truth = align_truth(read_features(inputs.labels), time_origin(written_set))
            scores = evaluate(truth, written_set.features)
            write_json(out / EVALUATION, to_json(scores))
            written.append(out / EVALUATION)
            record["scores"] = {k: s.to_dict(details=False) for k, s in scores.items()}
            if opts.reconstruct:
                record["reconstruction"] = _reconstruct(
                    inputs, out, detection.document, truth, opts, written
                )
        elif opts.reconstruct and opts.by_rule:
            record["reconstruction"] = _reconstruct(
                inputs, out, detection.document, None, opts, written
            )
        elif opts.reconstruct:
            raise InputError(
                f"--reconstruct approves by the ground truth, and this demo has no {LABELS} "
                "(or approve by rule: --accept-kind/--reject-kind)",
                inputs.demo,
            )
    except Exception as err:  # noqa: BLE001 - a bad demo never stops the others
        record["status"] = "failed"
        record["error"] = _one_line(err)
        record["error_kind"] = "input" if isinstance(err, InputError) else "internal"
        if os.environ.get("TACIT_DEBUG"):
            import traceback

            record["traceback"] = traceback.format_exc()
    record["seconds"] = round(time.perf_counter() - start, 4)  # [s] wall time of this demo
    record["stamp"] = stamp_
    record["outputs"] = {str(p.relative_to(out)): _sha256(p) for p in written if p.is_file()}
    write_json(out / RECORD, record)
    return record


def _reconstruct(
    inputs: DemoInputs,
    out: Path,
    document: Mapping[str, Any],
    truth: Sequence[Any] | None,
    opts: BatchOptions,
    written: list[Path],
) -> dict[str, Any]:
    """approve (by the kind rules, else by the truth) -> compile -> reconstruct (placed by
    ``opts.base`` and ``opts.grasp``), through the verbs' own functions."""
    from tacit.features.compile import compile_file
    from tacit.features.io import FeatureSet, write_features
    from tacit.features.spec import save_spec
    from tacit.reconstruction.reconstruct import ReconstructionConfig, reconstruct_files
    from tacit.steps import parse_placement

    detected = FeatureSet.from_dict(document, str(out / FEATURES))
    if opts.by_rule:
        from tacit.features.approve import apply_decisions

        decided = apply_decisions(
            dict(document),
            accept_kinds=opts.accept_kinds or (),
            reject_kinds=opts.reject_kinds or (),
        )
        accept = [f["id"] for f in decided["features"] if f["approved"] is True]
    else:
        from tacit.features.evaluate import truth_oracle

        accept, _ = truth_oracle(truth or [], detected.features, opts.approve_kinds)
    chosen = set(accept)
    approved = [replace(f, approved=f.id in chosen) for f in detected.features]
    write_features(
        out / APPROVED,
        FeatureSet(tuple(approved), detected.demo, detected.parameters, detected.surfaces),
    )
    written.append(out / APPROVED)
    spec, _ = compile_file(out / APPROVED)
    save_spec(spec, out / SPEC)
    written.append(out / SPEC)
    from tacit.perception.readers import read_demo

    config = ReconstructionConfig(replay_html=False, plots=False)
    run = reconstruct_files(
        out / SPEC,
        out / RECONSTRUCTION,
        inputs.demo,
        opts.robot,
        config,
        min_rate=20.0,
        demo=read_demo(inputs.demo, opts.reader()),
        demo_reader=dict(opts.source),
        base=parse_placement(opts.base, "auto", "--base"),
        grasp=parse_placement(opts.grasp, "ee", "--grasp"),
    )
    written.extend(p for p in map(Path, run.files.values()) if p.is_file())
    optimized = run.metrics["optimized"]
    missed = [c["id"] for c in optimized["constraints"] if not c["held"]]
    return {
        "approved": len(accept),
        "constraints": len(spec.constraints),
        "held": int(optimized["held"]),
        "total": int(optimized["total"]),
        "missed": missed,
    }


# ----------------------------------------------------------------------------- the batch


@dataclass
class BatchResult:
    """What :func:`run_batch` did: one record per demo (dataset order) and the summary."""

    records: list[dict[str, Any]]
    summary: dict[str, Any]
    reused: int
    seconds: float  # [s] wall time

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.records if r["status"] != "ok"]

    @property
    def exit_code(self) -> int:
        """0 all ok; EXIT_FAILED (4) any demo failed; EXIT_MISSED (3) a constraint missed."""
        if self.failed:
            return EXIT_FAILED
        if any((r.get("reconstruction") or {}).get("missed") for r in self.records):
            return EXIT_MISSED
        return 0


def run_batch(
    demos: Sequence[DemoInputs],
    out_dir: str | os.PathLike,
    options: BatchOptions,
    client: Any = None,
    dataset: str = "",
    force: bool = False,
    connect: Callable[[], AbstractContextManager[Any]] | None = None,
    log: Callable[[str], None] | None = None,
) -> BatchResult:
    """Run (or reuse) every demo on ``client`` (None: in this process) and write the summary.

    Writes ``OUT/<demo>/...`` (the tasks), then ``OUT/summary.json``, ``OUT/results.csv`` and
    ``OUT/f1.png``. ``force``: run every demo even when its outputs are current. ``connect``:
    instead of ``client``, a function returning a context manager that yields one (e.g.
    ``tacit.cluster.dask_client``), entered only when a demo must run: a rerun with every demo
    current starts no cluster. ``log``: told how many demos run, and where.
    """
    from tacit.cluster import run_tasks, worker_memory

    start = time.perf_counter()
    out = Path(out_dir)
    packages = CODE_PACKAGES + (RECONSTRUCTION_PACKAGES if options.reconstruct else ())
    code = code_hash(packages)
    records: list[dict[str, Any] | None] = [None] * len(demos)
    todo = []
    for i, d in enumerate(demos):
        if not _NAME.match(d.name) or d.name in (".", "..", RECORD):
            raise InputError(f"{d.name!r} cannot be an output folder name", d.demo)
        s = stamp(d, options, str(out), code)
        old = None if force else current_record(out / d.name, s)
        if old is not None:
            records[i] = {**old, "reused": True}
        else:
            todo.append((i, (d, str(out / d.name), options.to_dict(), s)))
    reused = len(demos) - len(todo)
    tasks = [args for _, args in todo]
    memory: dict[str, float] = {}
    with connect() if connect is not None and todo else nullcontext(client) as client:
        out.mkdir(parents=True, exist_ok=True)  # once started: a refused start writes nothing
        if log is not None:
            where = "this process" if client is None else "Dask"
            if client is not None:
                where = f"{len(client.scheduler_info()['workers'])} Dask worker(s)"
            log(f"{len(demos)} demo(s): {reused} current, {len(todo)} to run on {where}")
        lines = log is not None and not _terminal()  # a log or pipe: a line per finished demo
        for k, (j, record, error) in enumerate(run_tasks(client, process_demo, tasks, "batch")):
            i, (d, folder, _, s) = todo[j]
            if error is not None:  # the task itself died (a worker lost): record it as failed
                record = _lost(d, folder, s, error)
            records[i] = record
            if lines:
                log(_finished(k + 1, len(todo), record))
        if todo:
            memory = worker_memory(client)
    done = [r for r in records if r is not None]
    summary = summarise(done, options, dataset, str(out), memory, reused)
    summary["seconds"] = round(time.perf_counter() - start, 3)
    write_json(out / "summary.json", summary)
    write_results_csv(out / "results.csv", summary["rows"])
    plot_f1(out / "f1.png", summary)
    return BatchResult(done, summary, reused, time.perf_counter() - start)


def _terminal() -> bool:
    """Is stderr, where the batch's bar is drawn, a terminal."""
    import sys

    return sys.stderr.isatty()


def _finished(k: int, n: int, record: Mapping[str, Any]) -> str:
    """``"3/10 take3: ok, 12 feature(s), 4.2 s"``: one demo done, for a log."""
    what = "failed" if record.get("status") != "ok" else "ok"
    if what == "ok" and "features" in record:
        what += f", {record['features']} feature(s)"
    seconds = record.get("seconds")
    timing = "" if seconds is None else f", {seconds:.1f} s"
    return f"{k}/{n} {record.get('demo')}: {what}{timing}"


def _lost(d: DemoInputs, folder: str, stamp_: str, error: BaseException) -> dict[str, Any]:
    record = {
        "format": f"{FORMAT}.result",
        "version": VERSION,
        "demo": d.name,
        "inputs": asdict(d),
        "status": "failed",
        "error": _one_line(error),
        "error_kind": "internal",
        "stamp": stamp_,
        "outputs": {},
    }
    write_json(Path(folder) / RECORD, record)
    return record
