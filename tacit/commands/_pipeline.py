"""Steps shared by several verbs (simulate, demo)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path


def write_simulation(
    task, out: Path, seed: int, rate: float, noise: str, video: bool, move=None
) -> str:
    """Simulate, label and write demo.csv, truth.csv, scene.ply, scene.json (the true
    obstacles), labels.json; return a summary.

    ``move``: world2frame (4, 4), the generated world moved into another frame (a demonstration
    recorded elsewhere: ``perception.synthetic.moved``), before it is labelled."""
    from tacit.core.fileio import write_json
    from tacit.features.config import DetectionConfig
    from tacit.features.truth import label, labels_document
    from tacit.perception.synthetic import simulate, write_ply

    sim = simulate(task, seed=seed, rate=rate, noise=noise)
    if move is not None:
        from tacit.perception.synthetic import moved

        if video:
            from tacit.core.errors import InputError

            raise InputError("a video is rendered in the default world only", "--video")
        sim = moved(sim, move)
    config = DetectionConfig()
    labels = label(sim.clean, sim.surfaces, sim.segments, config)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sim.demo.write(out / "demo.csv")
    truth = sim.clean.resample(rate)
    truth.write(out / "truth.csv")
    write_ply(out / "scene.ply", sim.scene_points)
    write_json(out / "scene.json", {"format": "tacit.scene", "version": 1,
                                    "obstacles": list(sim.obstacles)})  # fmt: skip
    write_json(out / "labels.json", labels_document(labels, sim.surfaces, config))
    lines = [
        f"tacit simulate: {sim.task} (seed {seed}, {rate:g} Hz, noise {noise}) -> {out}/"
        + ("" if move is None else " moved into another frame"),
        f"  demo.csv    {len(sim.demo)} frames over {sim.demo.duration:.1f} s",
        f"  scene.ply   {len(sim.scene_points)} points, {len(sim.surfaces)} true surface(s)",
        f"  scene.json  {len(sim.obstacles)} true obstacle(s) (tacit.scene)",
        f"  labels.json {len(labels)} true features"
        + (": " if labels else "")
        + ", ".join(f"{k} {n}" for k, n in sorted(Counter(f["kind"] for f in labels).items())),
    ]
    if video:
        from tacit.perception.render import render_video

        result = render_video(truth, out, seed=seed, level=noise)
        lines.append(
            f"  {result.video.name:<11} {result.n_frames} frames at {result.fps:g} Hz, "
            f"{result.camera.width}x{result.camera.height}; {result.camera_file.name}"
        )
        lines.append(f"  track it:   {result.command(out / 'tracked.csv')}")
    return "\n".join(lines)
