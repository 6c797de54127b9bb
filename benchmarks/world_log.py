"""The PyBullet logging hook per step: the plain per-step calls against ``world_log``'s hook.

Same seeded UR5 random walk for every variant (one process, interleaved in rounds; the
machine is shared, read the ratios):

- ``plain``: what the hook did before: ``set_configuration``, ``move_human``,
  ``link_distances`` every step;
- ``hook``: ``world_logger`` without its broad phase (rows filled in place);
- ``broad_phase``: ``world_logger`` as ``isocert simulate`` runs it.

Two scenes: ``near`` (the person within 0.5 m of the arm, as in the paper cell: the broad
phase can skip nothing) and ``crossing`` (the person comes from 1.5 m, crosses and leaves).
Prints JSON: median us per step over rounds, the spread, and the share of skipped queries.

    .venv/bin/python benchmarks/world_log.py [--steps 3000] [--rounds 5]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from isocert.model.robot import RobotModel
from isocert.sim.world import PyBulletWorld
from isocert.sim.world_log import world_logger

REPO = Path(__file__).resolve().parents[1]
Q0 = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])


def _scene(steps: int, near: bool) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(1)
    qdot = np.cumsum(rng.normal(0.0, 0.05, (steps, 6)), axis=0).clip(-1.0, 1.0)
    q = Q0 + np.cumsum(qdot * 0.002, axis=0)
    s = np.linspace(-1.0, 1.0, steps)[:, None]
    target = np.array([[0.49, -0.12, 0.39]])
    if near:
        centres = target + 0.2 * np.sin(3.0 * s)[:, :, None] * np.array([[1.0, 0.0, 0.0]])
    else:
        centres = target + np.abs(s)[:, :, None] * np.array([[1.5, 0.0, 0.3]])
    return q, centres


def _plain(world: PyBulletWorld, q: np.ndarray, c: np.ndarray) -> float:
    t0 = time.perf_counter()
    for k in range(q.shape[0]):
        world.set_configuration(q[k])
        world.move_human(c[k])
        world.link_distances()
    return (time.perf_counter() - t0) / q.shape[0] * 1e6


def _hook(world: PyBulletWorld, q: np.ndarray, c: np.ndarray, broad: bool) -> tuple[float, float]:
    on_step, _ = world_logger(world, c, normals=np.zeros((q.shape[0], 1, 10, 3)), broad_phase=broad)
    t0 = time.perf_counter()
    for k in range(q.shape[0]):
        on_step(k, q[k])
    us = (time.perf_counter() - t0) / q.shape[0] * 1e6
    total = on_step.queries + on_step.skipped  # type: ignore[attr-defined]
    return us, on_step.skipped / total  # type: ignore[attr-defined]


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    robot = RobotModel.from_urdf(REPO / "cells" / "robots" / "ur5.urdf")
    out: dict[str, Any] = {}
    with PyBulletWorld(robot, [0.05], dt=0.002, gravity=False) as world:
        for scene in ("near", "crossing"):
            q, c = _scene(args.steps, scene == "near")
            rows: dict[str, list[float]] = {"plain": [], "hook": [], "broad_phase": []}
            skipped = 0.0
            for _ in range(args.rounds):
                rows["plain"].append(_plain(world, q, c))
                rows["hook"].append(_hook(world, q, c, False)[0])
                us, skipped = _hook(world, q, c, True)
                rows["broad_phase"].append(us)
            med = {k: float(np.median(v)) for k, v in rows.items()}
            out[scene] = {
                **{f"{k}_median_us": round(v, 1) for k, v in med.items()},
                **{f"{k}_spread_us": round(float(np.ptp(rows[k])), 1) for k in rows},
                "skipped_share": round(skipped, 3),
                "plain_over_broad_phase": round(med["plain"] / med["broad_phase"], 2),
            }
    print(json.dumps({"benchmark": "world_log", "steps": args.steps, **out}, indent=2))


if __name__ == "__main__":
    main()
