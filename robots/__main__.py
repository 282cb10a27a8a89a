"""``python -m tacit.robots``: the registered arms as a Markdown table (name, dof, ee frame)."""

from __future__ import annotations

import numpy as np

from tacit.robots.registry import REGISTRY, known_robots, load_robot


def table() -> str:
    """One row per registered robot, loaded for real (dof and frames come from the model)."""
    rows = [
        "| robot | dof | ee frame | locked joints | home ee position [m] | URDF |",
        "|---|---|---|---|---|---|",
    ]
    for name in known_robots():
        robot = load_robot(name)
        home = robot.ee_placements(robot.q_home)[0, :3, 3]
        locked = ", ".join(robot.locked_joints) or "none"
        xyz = ", ".join(f"{v:.2f}" for v in np.round(home, 2) + 0.0)
        rows.append(
            f"| `{name}` | {robot.nq} | `{robot.ee_frame}` | {locked} | ({xyz}) "
            f"| `{REGISTRY[name].urdf}` |"
        )
    return "\n".join(rows)


if __name__ == "__main__":
    print(table())
