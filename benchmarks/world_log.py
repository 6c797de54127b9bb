"""The PyBullet logging hook per step, old code against new on the same recorded steps.

1. Records every ``on_step(k, q)`` of the five PyBullet runs of ``isocert simulate
   cells/ur5_paper.yaml --gamma 1 15`` (the executed q of each step and the run's TRUE human
   positions; the q do not depend on the hook), plus two synthetic UR5 scenes: ``near`` (the
   person within 0.5 m of the arm, as in the paper cell: the broad phase can skip nothing)
   and ``crossing`` (the person comes from 1.5 m, crosses the arm and leaves).
2. Replays them in two processes, one with the old code (``--old DIR``, else ``git archive
   <--old-ref>`` of this repository: its ``isocert`` on ``PYTHONPATH``), one with this
   worktree's: run by run, the side going first alternating, ``--rounds`` times, each run
   in a fresh world, every call of the hook timed (wall and CPU) under ``gc.freeze``.
3. Prints JSON: per recorded run and in total, the median us per step of each side over
   the rounds (``*_cpu_us``: process CPU time), ``old_over_new``, the hook's region
   queries made and skipped, whether the two sides logged the same bits (SHA-256 of
   every distance and normal row), and ``pybullet_floor_us``: the bare PyBullet calls of a
   hook that queries every step (no memo, no broad phase, no point read), measured in the
   new side's processes: what no change to the Python around them can go below.

    .venv/bin/python benchmarks/world_log.py [--rounds 5] [--old DIR | --old-ref main]
"""

from __future__ import annotations

import argparse
import gc
import hashlib
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
CELL = REPO / "cells" / "ur5_paper.yaml"
Q0 = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
SCENE_STEPS = 3000


def _scene(steps: int, near: bool) -> tuple[np.ndarray, np.ndarray]:
    """A seeded UR5 random walk (T, 6) rad and one sphere's centres (T, 1, 3) m."""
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


def record(path: Path) -> None:
    """The recorded runs into ``path`` (.npz): per run ``<name>.k``, ``.q``, ``.positions``,
    ``.broad`` (the broad phase on?) and ``.max_distance``."""
    from isocert.jobs.simulate import simulate_cell
    from isocert.model.build import load_cell
    from isocert.sim import world_log

    runs: list[dict[str, Any]] = []
    init, call = world_log.WorldLogger.__init__, world_log.WorldLogger.__call__

    def recording_init(self: Any, world: Any, positions: Any, md: float, n: Any, b: bool) -> None:
        init(self, world, positions, md, n, b)
        self._rec = {"positions": positions.copy(), "broad": b, "max_distance": md, "k": []}
        self._rec["q"] = []
        runs.append(self._rec)

    def recording_call(self: Any, k: int, q: Any) -> None:
        self._rec["k"].append(k)
        self._rec["q"].append(np.array(q, dtype=np.float64))
        call(self, k, q)

    world_log.WorldLogger.__init__ = recording_init  # type: ignore[method-assign,assignment]
    world_log.WorldLogger.__call__ = recording_call  # type: ignore[method-assign]
    try:
        result = simulate_cell(load_cell(CELL), gammas=[1.0, 15.0], workers=1)
    finally:
        world_log.WorldLogger.__init__ = init  # type: ignore[method-assign]
        world_log.WorldLogger.__call__ = call  # type: ignore[method-assign]
    arrays: dict[str, np.ndarray] = {}
    for run, r in zip(result.runs, runs, strict=True):
        name = run.name
        arrays |= {
            f"{name}.k": np.array(r["k"]), f"{name}.q": np.array(r["q"]),
            f"{name}.positions": r["positions"], f"{name}.broad": np.array(r["broad"]),
            f"{name}.max_distance": np.array(r["max_distance"]),
        }  # fmt: skip
    for scene in ("near", "crossing"):
        q, c = _scene(SCENE_STEPS, scene == "near")
        arrays |= {
            f"scene_{scene}.k": np.arange(SCENE_STEPS), f"scene_{scene}.q": q,
            f"scene_{scene}.positions": c, f"scene_{scene}.broad": np.array(True),
            f"scene_{scene}.max_distance": np.array(0.5),
        }  # fmt: skip
    np.savez(path, **arrays)  # type: ignore[arg-type]


def serve(path: Path) -> None:
    """Replay the recorded runs of ``path`` named on stdin, one per line, through a fresh
    ``world_logger`` of the imported isocert; per run a JSON line on stdout: us per step
    (wall, CPU), queries, skipped, the SHA-256 of the distance and normal rows, and the
    floor's seconds (``_floor``)."""
    from isocert.model.build import load_cell

    data = dict(np.load(path))
    cell = load_cell(CELL)
    print(json.dumps(sorted({key.rsplit(".", 1)[0] for key in data})), flush=True)
    for line in sys.stdin:
        print(json.dumps(_replay(data, cell, line.strip()), allow_nan=False), flush=True)


def _replay(data: dict[str, np.ndarray], cell: Any, name: str) -> dict[str, Any]:
    from isocert.model.robot import RobotModel
    from isocert.sim.world import PyBulletWorld
    from isocert.sim.world_log import world_logger

    if name.startswith("scene_"):
        robot = RobotModel.from_urdf(REPO / "cells" / "robots" / "ur5.urdf")
        world = PyBulletWorld(robot, [0.05], dt=0.002, gravity=False)
    else:  # the paper cell's kinematic mode: a world without gravity
        world = PyBulletWorld.from_cell(cell, gravity=False)
    with world:
        ks, qs = data[f"{name}.k"].tolist(), list(data[f"{name}.q"])
        positions = data[f"{name}.positions"]
        normals = np.zeros((positions.shape[0], world.n_regions, len(world.link_names), 3))
        on_step, series = world_logger(
            world, positions, max_distance=float(data[f"{name}.max_distance"]),
            normals=normals, broad_phase=bool(data[f"{name}.broad"]),
        )  # fmt: skip
        gc.collect()
        gc.freeze()  # as a simulate worker does (jobs/simulate_pool.py)
        c0, t0 = time.process_time(), time.perf_counter()
        for k, q in zip(ks, qs, strict=True):
            on_step(k, q)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        gc.unfreeze()
        digest = hashlib.sha256(series.tobytes() + normals.tobytes()).hexdigest()
        return {
            "steps": len(ks), "wall_s": wall, "cpu_s": cpu, "sha256": digest,
            "queries": on_step.queries, "skipped": on_step.skipped,  # type: ignore[attr-defined]
            "floor_s": _floor(world, data[f"{name}.q"], positions[ks]),
        }  # fmt: skip


def _floor(world: Any, q: np.ndarray, centres: np.ndarray) -> float:
    """Seconds of the bare PyBullet calls of a hook that queries every region every step:
    a joint reset where q changed, a sphere reset and one query out to 0.5 m per region,
    nothing read from the points (the inputs prepared beforehand)."""
    from isocert.sim.pybullet_quiet import pb

    body, cid, joints = world.body_id, world.client_id, list(world.joint_indices)
    zero = [[0.0] for _ in joints]
    targets = [[[v] for v in row] for row in q.tolist()]
    changed = [True] + [bool(np.any(a != b)) for a, b in zip(q[1:], q[:-1], strict=True)]
    spheres = list(enumerate(world.sphere_ids))
    steps = [[c[r] for r, _ in spheres] for c in centres.tolist()]
    identity = (0.0, 0.0, 0.0, 1.0)
    gc.collect()
    gc.freeze()
    t0 = time.perf_counter()
    for target, change, cs in zip(targets, changed, steps, strict=True):
        if change:
            pb.resetJointStatesMultiDof(
                body, joints, targetValues=target, targetVelocities=zero, physicsClientId=cid
            )
        for r, sphere in spheres:
            pb.resetBasePositionAndOrientation(sphere, cs[r], identity, physicsClientId=cid)
            pb.getClosestPoints(body, sphere, 0.5, physicsClientId=cid)
    seconds = time.perf_counter() - t0
    gc.unfreeze()
    return seconds


def _old_tree(ref: str, into: Path) -> Path:
    blob = subprocess.run(
        ["git", "-C", str(REPO), "archive", ref, "isocert", "body_regions", "cells"],
        check=True, capture_output=True,
    ).stdout  # fmt: skip
    with tarfile.open(fileobj=BytesIO(blob)) as tar:
        tar.extractall(into, filter="data")
    return into


class _Server:
    """A replaying process (``serve``) with ``tree``'s isocert on its path."""

    def __init__(self, tree: Path, path: Path) -> None:
        env = dict(os.environ, PYTHONPATH=str(tree))
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        self.proc = subprocess.Popen(
            [sys.executable, __file__, "--serve", str(path)], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, text=True, env=env, cwd=tempfile.gettempdir(),
        )  # fmt: skip
        self.names: list[str] = json.loads(self._line())

    def _line(self) -> str:
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the replaying process ended (exit {self.proc.wait()})")
        return line

    def replay(self, name: str) -> dict[str, Any]:
        assert self.proc.stdin is not None
        self.proc.stdin.write(name + "\n")
        self.proc.stdin.flush()
        result: dict[str, Any] = json.loads(self._line())
        return result

    def close(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        self.proc.wait()


def _summary(old: list[dict[str, Any]], new: list[dict[str, Any]]) -> dict[str, Any]:
    def med(rounds: list[dict[str, Any]], name: str, key: str) -> float:
        values = [r[name][key] / r[name]["steps"] for r in rounds]
        return float(np.median(values) * 1e6)

    out: dict[str, Any] = {}
    for name in new[0]:
        row = {"steps": new[0][name]["steps"]}
        for side, rounds in (("old", old), ("new", new)):
            row[f"{side}_us"] = round(med(rounds, name, "wall_s"), 2)
            row[f"{side}_cpu_us"] = round(med(rounds, name, "cpu_s"), 2)
            row[f"{side}_queries"] = rounds[0][name]["queries"]
            row[f"{side}_skipped"] = rounds[0][name]["skipped"]
        floor = [r[name]["floor_s"] / r[name]["steps"] for r in new]
        row["pybullet_floor_us"] = round(float(np.median(floor) * 1e6), 2)
        row["old_over_new"] = round(row["old_us"] / row["new_us"], 3)
        row["old_over_new_cpu"] = round(row["old_cpu_us"] / row["new_cpu_us"], 3)
        shas = {r[name]["sha256"] for r in old + new}
        row["same_rows"] = len(shas) == 1
        out[name] = row
    paper = [n for n in new[0] if not n.startswith("scene_")]

    def total(rounds: list[dict[str, Any]], key: str) -> float:
        per_round = [sum(r[n][key] for n in paper) for r in rounds]
        steps: int = sum(new[0][n]["steps"] for n in paper)
        return float(np.median(per_round)) / steps * 1e6

    t = {f"{s}_{k}": round(total(r, f"{k}_s"), 2) for s, r in (("old", old), ("new", new))
         for k in ("wall", "cpu")}  # fmt: skip
    t["pybullet_floor"] = round(total(new, "floor_s"), 2)
    t["old_over_new"] = round(t["old_wall"] / t["new_wall"], 3)
    t["old_over_new_cpu"] = round(t["old_cpu"] / t["new_cpu"], 3)
    t["same_rows"] = all(out[n]["same_rows"] for n in paper)
    out["paper_cell_total_us_per_step"] = t
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--old", type=Path, default=None, help="a tree holding the old isocert")
    parser.add_argument("--old-ref", default="main", help="git ref of the old code (no --old)")
    parser.add_argument("--serve", type=Path, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve is not None:
        serve(args.serve)
        return
    with tempfile.TemporaryDirectory() as tmp:
        steps = Path(tmp) / "steps.npz"
        record(steps)
        old_tree = args.old or _old_tree(args.old_ref, Path(tmp) / "old")
        servers = _Server(old_tree, steps), _Server(REPO, steps)
        old: list[dict[str, Any]] = [{} for _ in range(args.rounds)]
        new: list[dict[str, Any]] = [{} for _ in range(args.rounds)]
        try:
            for i in range(args.rounds):  # run by run, the side going first alternating
                for j, name in enumerate(servers[1].names):
                    sides = [(servers[0], old), (servers[1], new)]
                    for server, rounds in sides if (i + j) % 2 == 0 else sides[::-1]:
                        rounds[i][name] = server.replay(name)
        finally:
            for server in servers:
                server.close()
    result = {
        "benchmark": "world_log",
        "cell": "cells/ur5_paper.yaml --gamma 1 15 (PyBullet, kinematic mode)",
        "old": str(args.old or args.old_ref),
        "rounds": args.rounds,
        "cpus": os.cpu_count(),
        "runs": _summary(old, new),
    }
    print(json.dumps(result, indent=2, allow_nan=False))


if __name__ == "__main__":
    main()
