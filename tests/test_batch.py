"""``tacit batch``: the dataset, byte-identical detections, scores, resuming, Dask clusters."""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from tacit.batch import BatchOptions, find_demos, read_summary, run_batch
from tacit.cli import main
from tacit.cluster import _check_workers, code_root, dask_client
from tacit.commands._pipeline import write_simulation
from tacit.core.errors import InputError
from tacit.features.config import DetectionConfig

ROOT = Path(__file__).resolve().parents[1]
GOOD = (("checkout_scan", 0), ("pour", 1), ("carry_glass", 2))


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """Three simulated demo folders (30 Hz) and one whose demo.csv lacks columns."""
    root = tmp_path_factory.mktemp("dataset")
    for task, seed in GOOD:
        write_simulation(task, root / f"{task}_{seed}", seed, 30.0, "default", False)
    (root / "broken").mkdir()
    (root / "broken" / "demo.csv").write_text("t,x,y\n0,1,2\n0.1,1,2\n")
    (root / "not_a_demo").mkdir()  # no demo.csv: not part of the dataset
    return root


@pytest.fixture(scope="module")
def serial(dataset, tmp_path_factory):
    """``tacit batch --workers 0`` (this process): the reference results, and what it printed."""
    out = tmp_path_factory.mktemp("serial")
    code, printed, errors = _run(["batch", str(dataset), "--out", str(out), "--workers", "0"])
    return out, code, printed, errors


def _run(argv: list[str]) -> tuple[int, str, str]:
    """``tacit ARGV`` in this process: exit code, stdout, stderr."""
    import contextlib
    import io

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def _names() -> list[str]:
    return [f"{task}_{seed}" for task, seed in GOOD]


def test_find_demos_in_a_folder_and_a_list(dataset, tmp_path):
    demos = find_demos(dataset)
    assert [d.name for d in demos] == ["broken", "carry_glass_2", "checkout_scan_0", "pour_1"]
    pour = demos[-1]
    assert pour.scene == str(dataset / "pour_1" / "scene.ply")
    assert pour.labels == str(dataset / "pour_1" / "labels.json")
    assert find_demos(dataset, "surfaces.json")[-1].scene is None  # named, absent: no scene

    lone = tmp_path / "take7.csv"
    shutil.copy(dataset / "pour_1" / "demo.csv", lone)
    listing = tmp_path / "list.txt"
    listing.write_text(
        f"# a list of demos\n{dataset / 'pour_1'}\n\ntake7.csv\n"
        f"{dataset / 'checkout_scan_0' / 'demo.csv'}\n"
    )
    demos = find_demos(listing)
    assert [d.name for d in demos] == ["pour_1", "take7", "checkout_scan_0"]
    assert demos[1].scene is None and demos[1].labels is None
    assert demos[2].labels == str(dataset / "checkout_scan_0" / "labels.json")

    listing.write_text(f"{dataset / 'pour_1'}\n{dataset / 'pour_1'}\n")
    with pytest.raises(InputError, match=r"list.txt:2: demo name 'pour_1' is already used"):
        find_demos(listing)
    listing.write_text("missing_folder\n")
    with pytest.raises(InputError, match=r"list.txt:1: 'missing_folder': no such demo"):
        find_demos(listing)
    with pytest.raises(InputError, match="no demo folders"):
        find_demos(dataset / "not_a_demo")


def test_batch_writes_what_detect_and_evaluate_write(dataset, serial, tmp_path):
    out, code, printed, errors = serial
    assert code == 4  # one demo failed, the others ran
    (line,) = errors.strip().splitlines()  # one line for the one failed demo
    assert line.startswith(
        f"tacit batch: broken: {dataset / 'broken' / 'demo.csv'}:1: missing column(s) "
        "z,qx,qy,qz,qw: header must contain t,x,y,z,qx,qy,qz,qw"
    )
    assert "4 demo(s): 3 ok (0 reused, current), 1 failed, 3 scored" in printed
    kinds: dict[str, list[int]] = {}
    for name in _names():
        demo = dataset / name
        mine = tmp_path / name / "features.json"
        argv = ["detect", str(demo / "demo.csv"), "--scene", str(demo / "scene.ply")]
        assert _run(argv + ["--out", str(mine)])[0] == 0
        # batch's files sit at another path: the demo field differs only by that path
        theirs = json.loads((out / name / "features.json").read_text())
        assert theirs["demo"] == os.path.relpath(demo / "demo.csv", out / name)
        detect_doc = json.loads(mine.read_text())
        detect_doc["demo"] = theirs["demo"]
        assert detect_doc == theirs
        code, evaluated, _ = _run(
            ["evaluate", "--truth", str(demo / "labels.json"), str(mine), "--json"]
        )
        assert code == 0
        assert json.loads((out / name / "evaluation.json").read_text()) == json.loads(evaluated)
        for kind, s in json.loads(evaluated)["kinds"].items():
            k = kinds.setdefault(kind, [0, 0, 0])
            k[0], k[1], k[2] = k[0] + s["tp"], k[1] + s["fp"], k[2] + s["fn"]

    summary = read_summary(out / "summary.json")
    assert summary["demos"] == {"total": 4, "ok": 3, "failed": 1, "scored": 3, "reused": 0}
    assert summary["failed"] == [
        {"demo": "broken", "error": errors.split("broken: ", 1)[1].strip()}
    ]
    for kind, (tp, fp, fn) in kinds.items():
        s = summary["kinds"][kind]
        assert (s["tp"], s["fp"], s["fn"]) == (tp, fp, fn), kind
        if tp + fp + fn:
            assert s["f1"] == pytest.approx(2 * tp / (2 * tp + fp + fn), abs=1e-12)
    assert sum(k[0] for k in kinds.values()) == summary["total"]["tp"] > 20
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert [r["demo"] for r in rows] == ["broken", *sorted(_names())]
    assert rows[0]["status"] == "failed" and "missing column" in rows[0]["error"]
    assert all(r["status"] == "ok" and int(r["features"]) > 5 for r in rows[1:])
    assert summary["workers"]["count"] == 1 and summary["workers"]["peak_memory_mb"]["local"] > 50
    png = (out / "f1.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10000


def test_same_bytes_as_detect_at_the_same_path(dataset, tmp_path):
    """With the same --out path, features.json is byte for byte what tacit detect writes."""
    out = tmp_path / "b"
    name = "pour_1"
    demo = dataset / name
    listing = tmp_path / "one.txt"
    listing.write_text(f"{demo}\n")
    config = tmp_path / "c.toml"
    config.write_text("[constant_speed]\ntolerance = 0.2\n")
    argv = ["batch", str(listing), "--out", str(out), "--workers", "0", "--config", str(config)]
    assert _run(argv)[0] == 0
    batch_bytes = (out / name / "features.json").read_bytes()
    argv = ["detect", str(demo / "demo.csv"), "--scene", str(demo / "scene.ply")]
    assert (
        _run(argv + ["--config", str(config), "--out", str(out / name / "features.json")])[0] == 0
    )
    assert (out / name / "features.json").read_bytes() == batch_bytes
    assert json.loads(batch_bytes)["parameters"]["constant_speed"]["tolerance"] == 0.2


def test_rerun_reuses_current_demos_only(dataset, tmp_path):
    data = tmp_path / "data"
    shutil.copytree(dataset, data)
    out = tmp_path / "out"
    assert _run(["batch", str(data), "--out", str(out), "--workers", "0"])[0] == 4
    mtimes = {n: (out / n / "features.json").stat().st_mtime_ns for n in _names()}
    time.sleep(0.01)

    code, printed, _ = _run(["batch", str(data), "--out", str(out), "--workers", "0"])
    assert code == 4 and "3 ok (3 reused, current), 1 failed" in printed  # failures rerun
    assert {n: (out / n / "features.json").stat().st_mtime_ns for n in _names()} == mtimes
    assert read_summary(out / "summary.json")["demos"]["reused"] == 3

    # a changed input reruns that demo alone; a deleted output too
    labels = data / "pour_1" / "labels.json"
    labels.write_text(labels.read_text().replace('"optional": false', '"optional": true', 1))
    (out / "checkout_scan_0" / "evaluation.json").unlink()
    code, printed, _ = _run(["batch", str(data), "--out", str(out), "--workers", "0"])
    assert "3 ok (1 reused, current)" in printed
    assert (out / "carry_glass_2" / "features.json").stat().st_mtime_ns == mtimes["carry_glass_2"]
    assert (out / "checkout_scan_0" / "evaluation.json").is_file()

    # other settings make every demo stale; a demo that now fails leaves no stale outputs
    config = tmp_path / "c.toml"
    config.write_text("[speed_below]\nthreshold = 0.08\n")
    (data / "pour_1" / "demo.csv").write_text("t,x\n")
    argv = ["batch", str(data), "--out", str(out), "--workers", "0", "--config", str(config)]
    code, printed, errors = _run(argv)
    assert code == 4 and "2 ok (0 reused, current), 2 failed" in printed
    assert "tacit batch: pour_1: " in errors
    assert not (out / "pour_1" / "features.json").exists()
    record = json.loads((out / "pour_1" / "result.json").read_text())
    assert record["status"] == "failed" and record["error_kind"] == "input"
    doc = json.loads((out / "carry_glass_2" / "features.json").read_text())
    assert doc["parameters"]["speed_below"]["threshold"] == 0.08
    # --force reruns current demos too; it deletes only what batch wrote
    (out / "carry_glass_2" / "spec.json").write_text("mine\n")
    code, printed, _ = _run(argv + ["--force"])
    assert "2 ok (0 reused, current)" in printed
    assert (out / "carry_glass_2" / "spec.json").read_text() == "mine\n"


def test_local_cluster_gives_the_serial_results(dataset, serial, tmp_path):
    out_serial = serial[0]
    demos = find_demos(dataset)
    options = BatchOptions(config=DetectionConfig().to_dict())
    with dask_client(workers=2) as client:
        # everything listens on the loopback interface only
        info = client.scheduler_info()
        assert client.scheduler.address.startswith("tcp://127.0.0.1:")
        assert len(info["workers"]) == 2
        assert all(w.startswith("tcp://127.0.0.1:") for w in info["workers"])
        pids = set(client.run(os.getpid).values())
        pids |= {p.pid for p in psutil.Process().children(recursive=True)} | {os.getpid()}
        listening = [
            c.laddr
            for pid in pids
            for c in psutil.Process(pid).net_connections("tcp")
            if c.status == psutil.CONN_LISTEN
        ]
        assert len(listening) >= 5  # scheduler, 2 workers, 2 nannies
        assert all(a.ip == "127.0.0.1" for a in listening), listening
        result = run_batch(demos, tmp_path, options, client)
    assert result.exit_code == 4
    assert result.summary["workers"]["count"] == 2
    serial_summary = read_summary(out_serial / "summary.json")
    assert result.summary["kinds"] == serial_summary["kinds"]
    assert result.summary["failed"] == serial_summary["failed"]
    for name in _names():
        mine = json.loads((tmp_path / name / "result.json").read_text())
        ref = json.loads((out_serial / name / "result.json").read_text())
        for key in ("status", "features", "kinds", "scores"):
            assert mine[key] == ref[key], (name, key)
        a = json.loads((tmp_path / name / "features.json").read_text())
        b = json.loads((out_serial / name / "features.json").read_text())
        assert a["features"] == b["features"] and a["parameters"] == b["parameters"]


def test_workers_must_import_this_code():
    class Stub:
        def scheduler_info(self):
            return {"workers": {"tcp://127.0.0.1:1": {}}}

        def run(self, fn):
            return {"tcp://127.0.0.1:1": "/somewhere/else"}

    with pytest.raises(InputError) as err:
        _check_workers(Stub(), code_root(), "tcp://127.0.0.1:8786")
    assert "imports tacit from /somewhere/else" in str(err.value)
    assert f"PYTHONPATH={code_root()}" in str(err.value)
    assert err.value.where == "--scheduler"


def test_bad_arguments_exit_2(dataset, tmp_path):
    out = str(tmp_path / "o")
    cases = [
        (["--robot", "panda"], "--robot only applies with --reconstruct"),
        (["--reconstruct", "--robot", "nao"], "unknown robot 'nao'"),
        (["--reconstruct", "--approve-kinds", "wobble"], "unknown kind 'wobble'"),
        (["--scheduler", "localhost"], "expected a scheduler address"),
        (["--workers", "-1"], "expected a non-negative number of workers"),
    ]
    for flags, message in cases:
        code, _, errors = _run(["batch", str(dataset), "--out", out, *flags])
        assert code == 2 and message in errors and len(errors.splitlines()) == 1, flags
    code, _, errors = _run(["batch", str(tmp_path / "nothing"), "--out", out])
    assert code == 2 and "no such folder or list file" in errors
    with pytest.raises(SystemExit) as exit_:
        _run(["batch", str(dataset), "--out", out, "--workers", "1", "--scheduler", "tcp://a:1"])
    assert exit_.value.code == 2
    assert not Path(out).exists() or not any(Path(out).iterdir())


def test_reconstruct_the_truth_approved_spec(dataset, tmp_path):
    listing = tmp_path / "one.txt"
    listing.write_text(f"{dataset / 'checkout_scan_0'}\n")
    out = tmp_path / "out"
    argv = ["batch", str(listing), "--out", str(out), "--workers", "0", "--reconstruct"]
    code, printed, errors = _run(argv + ["--approve-kinds", "intermediary_point"])
    assert code == 0, errors
    folder = out / "checkout_scan_0"
    approved = json.loads((folder / "approved.json").read_text())
    accepted = [f for f in approved["features"] if f["approved"]]
    assert [f["kind"] for f in accepted] == ["intermediary_point"]
    assert all(f["approved"] is False for f in approved["features"] if f not in accepted)
    spec = json.loads((folder / "spec.json").read_text())
    assert [c["kind"] for c in spec["constraints"]] == ["waypoint"]
    metrics = json.loads((folder / "reconstruction" / "metrics.json").read_text())
    assert metrics["optimized"]["held"] == metrics["optimized"]["total"] == 1
    summary = read_summary(out / "summary.json")
    assert summary["reconstruction"] == {"demos": 1, "held": 1, "total": 1, "all_held": 1}
    assert summary["rows"][0]["held"] == 1
    assert "1/1 approved constraints held" in printed
    # --reconstruct needs labels to approve by: a lone demo file fails, alone
    lone = tmp_path / "lone.csv"
    shutil.copy(dataset / "pour_1" / "demo.csv", lone)
    listing.write_text(f"{dataset / 'checkout_scan_0'}\n{lone}\n")
    code, printed, errors = _run(argv)
    assert code == 4 and "has no labels.json" in errors and "1 reused" not in printed


def _start(argv: list[str], env: dict) -> subprocess.Popen:
    return subprocess.Popen(
        argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
    )


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)
    if proc.stderr:
        proc.stderr.close()


def test_batch_on_a_separately_started_scheduler(dataset, serial, tmp_path):
    """`dask scheduler` + `dask worker` (subprocesses on 127.0.0.1), then `tacit batch
    --scheduler`: the same results as in this process."""
    bindir = Path(sys.executable).parent
    dask = bindir / "dask"
    if not dask.exists():
        pytest.skip(f"no dask command beside {sys.executable}")
    env = {**os.environ, "TACIT_QUIET": "1"}
    file = tmp_path / "scheduler.json"
    procs = []
    try:
        procs.append(
            _start(
                [str(dask), "scheduler", "--host", "127.0.0.1", "--port", "0",
                 "--no-dashboard", "--scheduler-file", str(file)],
                env,
            )
        )  # fmt: skip
        deadline = time.monotonic() + 60
        while not file.exists() and time.monotonic() < deadline:
            assert procs[0].poll() is None, procs[0].stderr.read().decode()
            time.sleep(0.2)
        address = json.loads(file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(
            _start(
                [str(dask), "worker", "--scheduler-file", str(file), "--nworkers", "1",
                 "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard",
                 "--local-directory", str(tmp_path / "worker")],
                env,
            )
        )  # fmt: skip
        listing = tmp_path / "good.txt"
        listing.write_text("\n".join(str(dataset / n) for n in _names()) + "\n")
        out = tmp_path / "out"
        done = subprocess.run(
            [sys.executable, "-m", "tacit", "batch", str(listing), "--out", str(out),
             "--scheduler", address],
            env=env, capture_output=True, text=True, timeout=300, cwd=tmp_path,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        assert "3 to run on 1 Dask worker(s)" in done.stdout
    finally:
        for proc in reversed(procs):
            _stop(proc)
    assert all(p.poll() is not None for p in procs)
    summary = read_summary(out / "summary.json")
    serial_summary = read_summary(serial[0] / "summary.json")
    assert summary["kinds"] == serial_summary["kinds"]
    assert summary["workers"]["count"] == 1
    for name in _names():
        a = json.loads((out / name / "features.json").read_text())
        b = json.loads((serial[0] / name / "features.json").read_text())
        assert a["features"] == b["features"]


def test_reader_flags_reach_every_demo(dataset, tmp_path):
    """A dataset recorded in millimetres: `batch --units mm` writes what `detect --units mm`
    writes, records the reader options, and a folder no reader takes is refused by line."""
    import numpy as np

    rows = np.genfromtxt(dataset / "pour_1" / "demo.csv", delimiter=",", names=True)
    take = tmp_path / "take_mm.csv"
    with take.open("w") as handle:
        handle.write("t,x,y,z,qx,qy,qz,qw\n")
        for r in rows:
            xyz = [1000.0 * r[k] for k in ("x", "y", "z")]
            quat = [r[k] for k in ("qx", "qy", "qz", "qw")]
            handle.write(",".join(f"{v:.9g}" for v in [r["t"], *xyz, *quat]) + "\n")
    listing = tmp_path / "mm.txt"
    listing.write_text("take_mm.csv\n")
    out = tmp_path / "out"
    code, _, errors = _run(["batch", str(listing), "--out", str(out), "--workers", "0",
                            "--units", "mm"])  # fmt: skip
    assert code == 0, errors
    batch_bytes = (out / "take_mm" / "features.json").read_bytes()
    doc = json.loads(batch_bytes)
    assert doc["parameters"]["reader"] == {"units": "mm"}
    assert read_summary(out / "summary.json")["options"]["source"] == {"units": "mm"}
    code, _, errors = _run(["detect", str(take), "--units", "mm",
                            "--out", str(out / "take_mm" / "features.json")])  # fmt: skip
    assert code == 0, errors
    assert (out / "take_mm" / "features.json").read_bytes() == batch_bytes
    metres = json.loads((dataset / "pour_1" / "labels.json").read_text())
    assert len(doc["features"]) >= len(metres["features"]) - 2  # the same motion, in metres
    # without the flag every position spans more than 10 m: the demo fails, alone
    code, _, errors = _run(["batch", str(listing), "--out", str(tmp_path / "o2"), "--workers", "0"])
    assert code == 4 and "--units mm" in errors

    (tmp_path / "empty_folder").mkdir()
    listing.write_text("take_mm.csv\nempty_folder\n")
    with pytest.raises(InputError, match=r"mm.txt:2: 'empty_folder': not a demo folder"):
        find_demos(listing)


def test_infer_surfaces_as_detect(dataset, tmp_path):
    """``--infer-surfaces`` reaches every demo: the same bytes as ``tacit detect
    --infer-surfaces`` without a scene, and the wipe's inferred plane is in them."""
    data = tmp_path / "data"
    write_simulation("wipe_table", data / "wipe", 0, 30.0, "default", False)
    (data / "wipe" / "scene.ply").unlink()  # no cloud: surfaces come from the motion only
    out = tmp_path / "b"
    argv = ["batch", str(data), "--out", str(out), "--workers", "0", "--infer-surfaces"]
    assert _run(argv)[0] == 0
    batch_bytes = (out / "wipe" / "features.json").read_bytes()
    assert any(s.get("inferred") for s in json.loads(batch_bytes)["surfaces"])
    argv = ["detect", str(data / "wipe" / "demo.csv"), "--infer-surfaces"]
    assert _run(argv + ["--out", str(out / "wipe" / "features.json")])[0] == 0
    assert (out / "wipe" / "features.json").read_bytes() == batch_bytes


def test_a_refused_start_writes_nothing_and_a_log_gets_a_line_per_demo(dataset, tmp_path):
    out = tmp_path / "o"
    argv = ["batch", str(dataset), "--out", str(out), "--scheduler", "tcp://127.0.0.1:1"]
    code, _, errors = _run(argv)
    assert code == 2 and "cannot reach the Dask scheduler" in errors and not out.exists()
    listing = tmp_path / "two.txt"
    listing.write_text(f"{dataset / 'checkout_scan_0'}\n{dataset / 'broken'}\n")
    before = os.environ.get("TACIT_QUIET")
    code, printed, errors = _run(["batch", str(listing), "--out", str(out), "--workers", "0"])
    assert code == 4 and os.environ.get("TACIT_QUIET") == before  # quiet only inside a demo
    lines = [ln for ln in printed.splitlines() if ln.startswith("tacit batch: ") and "/2 " in ln]
    assert len(lines) == 2, printed  # stdout is not a terminal here: one line per finished demo
    assert lines[0].startswith("tacit batch: 1/2 checkout_scan_0: ok, ")
    assert lines[0].endswith(" s") and "feature(s)" in lines[0]
    assert lines[1].startswith("tacit batch: 2/2 broken: failed")


def test_reconstruct_unlabelled_demos_approved_by_rule(dataset, tmp_path):
    lone = tmp_path / "lone" / "demo.csv"
    lone.parent.mkdir()
    shutil.copy(dataset / "checkout_scan_0" / "demo.csv", lone)  # no labels.json beside it
    listing = tmp_path / "one.txt"
    listing.write_text(f"{lone.parent}\n")
    out = tmp_path / "out"
    argv = ["batch", str(listing), "--out", str(out), "--workers", "0", "--reconstruct"]
    argv += ["--accept-kind", "intermediary_point", "--base", "0.05,0,0,0,0,0,1"]
    code, printed, errors = _run(argv)
    assert code == 0, errors
    approved = json.loads((out / "lone" / "approved.json").read_text())["features"]
    assert {f["kind"] for f in approved if f["approved"]} == {"intermediary_point"}
    assert all(f["approved"] is False for f in approved if f["kind"] != "intermediary_point")
    metrics = json.loads((out / "lone" / "reconstruction" / "metrics.json").read_text())
    assert metrics["base"][:3] == pytest.approx([0.05, 0.0, 0.0], abs=1e-12)
    assert metrics["optimized"]["held"] == metrics["optimized"]["total"] >= 1
    for flags, message in (
        (["--accept-kind", "wobble"], "unknown kind 'wobble'"),
        (["--accept-kind", "shaking", "--reject-kind", "shaking"], "both accepted and rejected"),
        (["--grasp", "1,2"], "--grasp"),
        (["--approve-kinds", "shaking", "--accept-kind", "shaking"], "one or the other"),
    ):
        code, _, errors = _run(["batch", str(listing), "--out", str(tmp_path / "x"),
                                "--reconstruct", *flags])  # fmt: skip
        assert code == 2 and message in errors and not (tmp_path / "x").exists(), flags
    code, _, errors = _run(["batch", str(listing), "--out", str(tmp_path / "x"), "--base", "auto"])
    assert code == 2 and "--base only applies with --reconstruct" in errors
