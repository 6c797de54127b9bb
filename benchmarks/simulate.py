"""The whole `isocert simulate cells/ur5_paper.yaml --gamma 1 15` command, old way against new.

Each measurement is a fresh process running the real command (imports, checks, human motion,
the five runs, the verdict and every file), timed from outside: wall time, CPU time (user +
system of the command and its workers) and the peak resident memory of its largest process.
The two ways, alternated in the same run, `--repeat` times each:

- ``old``: ``--workers 1`` (every run in the command's process) and ISOCERT_FIGURE_STORE=off
  (every figure drawn by matplotlib), as before issue 15's command-level work;
- ``new``: the defaults (``--workers`` = min(cores, runs), figures from the store).

The cell's runs execute in PyBullet worlds (``sim.mode: kinematic``: the joints are set, the
world measures every link's distance). ``kinematic_only`` is the pure kinematic loop with the
point-model checks only (``simulate_cell(plant_factory=KinematicPlant)``, no PyBullet; not a
command option), timed in this process around ``simulate_cell`` alone, ``workers=1`` against
the default, each with a fresh covering cache on the same store. A first, untimed command of
each way warms the caches (numba, coverings, hints, figures): the times are of a warm
machine, as a user re-running a cell sees them. Real-time factor = simulated time (the sum of
the runs' simulated seconds) / wall time. Prints JSON.

    .venv/bin/python benchmarks/simulate.py --repeat 3
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

REPO = Path(__file__).resolve().parents[1]
CELL = REPO / "cells" / "ur5_paper.yaml"
WAYS = {
    "old": (["--workers", "1"], {"ISOCERT_FIGURE_STORE": "off"}),
    "new": ([], {}),
}


def _command(cell: Path, out: Path, args: list[str]) -> list[str]:
    exe = Path(sys.executable).with_name("isocert")
    return [str(exe), "simulate", str(cell), "--gamma", "1", "15", "--out", str(out), *args]


def _once(cell: Path, out: Path, way: str, env: dict[str, str]) -> dict[str, float]:
    args, extra = WAYS[way]
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        _command(cell, out, args), env=env | extra,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode not in (0, 1, 3):
        raise SystemExit(f"{way}: isocert simulate exited {proc.returncode}")
    data = json.loads((out / "results.json").read_text())
    sim_s = sum(float(r["sim_time_s"]) for r in data["runs"])
    cpu = usage.ru_utime + usage.ru_stime
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "sim_s": sim_s,
        "real_time_factor": sim_s / wall,
        "peak_rss_MB": usage.ru_maxrss / 1024.0,
        "exit_code": float(proc.returncode),
    }


def _summary(rows: list[dict[str, float]]) -> dict[str, Any]:
    med = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
    return {
        "wall_s": [round(r["wall_s"], 3) for r in rows],
        "cpu_s": [round(r["cpu_s"], 3) for r in rows],
        "wall_s_median": round(med["wall_s"], 3),
        "cpu_s_median": round(med["cpu_s"], 3),
        "sim_s": round(med["sim_s"], 3),
        "real_time_factor_median": round(med["sim_s"] / med["wall_s"], 2),
        "real_time_factor_by_cpu": round(med["sim_s"] / med["cpu_s"], 2),
        "peak_rss_MB_max": round(max(r["peak_rss_MB"] for r in rows), 1),
        "exit_code": int(rows[0]["exit_code"]),
    }


def _kinematic_only(cache: Path, repeat: int) -> dict[str, Any]:
    """``simulate_cell`` with the pure kinematic loop, workers 1 against the default."""
    os.environ["ISOCERT_CACHE_DIR"] = str(cache)
    from isocert.jobs.simulate import simulate_cell
    from isocert.model.build import load_cell
    from isocert.safety.covering import CoveringCache
    from isocert.sim.loop import KinematicPlant
    from isocert.sim.runtime import tune_malloc

    tune_malloc()  # as the command does
    cell = load_cell(CELL)
    ways = {"old": 1, "new": None}

    def once(workers: int | None) -> dict[str, float]:
        fresh = CoveringCache(cell.spec.safety.ellipses)
        c0, t0 = time.process_time(), time.perf_counter()
        result = simulate_cell(
            cell, gammas=[1.0, 15.0], cache=fresh, workers=workers,
            plant_factory=lambda c: KinematicPlant(c.spec.controller.dt),
        )  # fmt: skip
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        children = _children_cpu()
        sim_s = sum(float(r.log.t[-1]) for r in result.runs)
        return {"wall_s": wall, "cpu_s": cpu + children, "sim_s": sim_s,
                "real_time_factor": sim_s / wall, "peak_rss_MB": 0.0, "exit_code": 0.0}  # fmt: skip

    for w in ways.values():
        once(w)  # warm-up
    rows: dict[str, list[dict[str, float]]] = {w: [] for w in ways}
    for k in range(repeat):
        for way in ways if k % 2 == 0 else reversed(list(ways)):
            rows[way].append(once(ways[way]))
    old, new = _summary(rows["old"]), _summary(rows["new"])
    for x in (old, new):
        del x["exit_code"], x["peak_rss_MB_max"]
    return {
        "old": old | {"way": "workers=1"},
        "new": new | {"way": "workers=None (auto)"},
        "old_over_new_wall": round(old["wall_s_median"] / new["wall_s_median"], 2),
    }


_SEEN_CHILDREN = [0.0]


def _children_cpu() -> float:
    """CPU seconds of the worker processes that ended since the last call."""
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    total = r.ru_utime + r.ru_stime
    delta, _SEEN_CHILDREN[0] = total - _SEEN_CHILDREN[0], total
    return delta


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="measurements per way and cell")
    parser.add_argument("--cache", type=Path, default=None, help="ISOCERT_CACHE_DIR to use")
    a = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="isocert-bench-") as tmp:
        root = Path(tmp)
        cache = a.cache or (root / "cache")
        env = os.environ | {"ISOCERT_CACHE_DIR": str(cache), "COLUMNS": "200"}
        # as installed: Python's bytecode cache on (the warm-up run writes it for this checkout)
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        cells = {"pybullet": CELL}
        mode = str(yaml.safe_load(CELL.read_text())["sim"].get("mode", "kinematic"))
        out: dict[str, Any] = {}
        for label, cell in cells.items():
            for way in WAYS:  # warm-up, untimed: numba, coverings, hints, figures
                _once(cell, root / f"{label}-warm-{way}", way, env)
            rows: dict[str, list[dict[str, float]]] = {w: [] for w in WAYS}
            for k in range(a.repeat):  # alternated, so a change of load hits both
                for way in WAYS if k % 2 == 0 else reversed(list(WAYS)):
                    rows[way].append(_once(cell, root / f"{label}-{way}-{k}", way, env))
            old, new = _summary(rows["old"]), _summary(rows["new"])
            out[label] = {
                "old": old,
                "new": new,
                "old_over_new_wall": round(old["wall_s_median"] / new["wall_s_median"], 2),
                "old_over_new_cpu": round(old["cpu_s_median"] / new["cpu_s_median"], 2),
            }
        _children_cpu()  # the commands above are not the kinematic loop's workers
        out["kinematic_only"] = _kinematic_only(cache, a.repeat)
        load = os.getloadavg()
    print(
        json.dumps(
            {
                "benchmark": "simulate (whole command)",
                "command": "isocert simulate cells/ur5_paper.yaml --gamma 1 15",
                "cell_sim_mode": mode,
                "ways": {"old": "--workers 1, ISOCERT_FIGURE_STORE=off", "new": "defaults"},
                "repeat": a.repeat,
                "machine": {
                    "python": platform.python_version(),
                    "cpu": platform.machine(),
                    "cores": len(os.sched_getaffinity(0)),
                    "load_average_1_5_15": [round(x, 2) for x in load],
                },
                **out,
                "targets": {"real_time_factor_pybullet": 20.0, "real_time_factor_kinematic": 40.0},
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
