"""Violation probability of the stress test, with confidence (docs/method.md section 10).

A randomised run is one stress sample: one human motion drawn independently of the others
(``SeedSequence(seed).spawn(N)``), run through the zcbf method at every gamma. It violates
when, at any gamma, a region's worst contact energy exceeds E_max or a step leaves S. With
k violations in N independent runs, the exact one-sided Clopper-Pearson upper bound at
confidence 1 - alpha on the violation probability p is the 1 - alpha quantile of
Beta(k + 1, N - k) (1 when k = N); for k = 0 it is 1 - alpha^(1/N), about 3/N at 95 %.
Per gamma the runs are independent across samples too, and get their own bound.

``stress_until`` runs batches until the bound falls below a target probability, a violation
appears, or a cap on the samples is reached. The draw of sample i does not depend on how
many samples are drawn, so the batches together are exactly the first N samples of one run.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from scipy.stats import beta

from isocert.errors import ModelError

if TYPE_CHECKING:
    from isocert.jobs.stress import RunSummary, SampleOutcome, StressResult
    from isocert.model.build import Cell

CONFIDENCE = 0.95


def clopper_pearson_upper(k: int, n: int, confidence: float = CONFIDENCE) -> float:
    """Exact one-sided upper bound on p from k successes in n trials (0 <= k <= n, n >= 1)."""
    if not (n >= 1 and 0 <= k <= n and 0.0 < confidence < 1.0):
        raise ModelError(f"Clopper-Pearson: k = {k}, n = {n}, confidence {confidence}")
    if k == n:
        return 1.0
    if k == 0:
        return float(1.0 - (1.0 - confidence) ** (1.0 / n))
    return float(beta.ppf(confidence, k + 1, n - k))


def samples_for(target: float, confidence: float = CONFIDENCE) -> int:
    """Fewest runs N for which 0 violations put the upper bound below ``target``."""
    if not (0.0 < target < 1.0):
        raise ModelError(f"target probability {target}; pass 0 < P < 1")
    n = math.ceil(math.log(1.0 - confidence) / math.log(1.0 - target))
    while clopper_pearson_upper(0, n, confidence) >= target:
        n += 1
    return n


def run_violates(r: RunSummary) -> bool:
    """A contact energy above E_max in some region, or a step outside S."""
    return r.steps_outside_safe_set > 0 or any(not g.passed for g in r.regions)


def sample_violates(o: SampleOutcome) -> bool:
    return any(run_violates(r) for r in o.runs)


def violation_summary(result: StressResult) -> dict[str, Any]:
    """The keys stress.json gains: runs_total, violations, violation_probability_upper_95,
    per gamma, and the sentence the console prints; over the samples inside the cell's
    declared human bound (those beyond it are counted apart, ``beyond_bound``)."""
    inside = [o for o in result.outcomes if o.inside_bound]
    beyond = [o for o in result.outcomes if not o.inside_bound]
    n = len(inside)
    k = sum(sample_violates(o) for o in inside)
    upper = clopper_pearson_upper(k, n) if n else 1.0
    per_gamma = []
    for g in result.settings.gammas:
        runs = [r for o in inside for r in o.runs if r.gamma == g]
        kg = sum(run_violates(r) for r in runs)
        per_gamma.append(
            {
                "gamma": g,
                "runs": len(runs),
                "violations": kg,
                "violation_probability_upper_95": clopper_pearson_upper(kg, len(runs))
                if runs
                else 1.0,
            }
        )
    return {
        "runs_total": n,
        "violations": k,
        "violation_probability_upper_95": upper,
        "violation_definition": "a randomised run (one sample, every gamma) with a contact "
        "energy above E_max in some region or a step outside S",
        "violation_per_gamma": per_gamma,
        "violation_sentence": sentence(k, n),
        "beyond_bound": {
            "runs_total": len(beyond),
            "violations": sum(sample_violates(o) for o in beyond),
        },
    }


def sentence(k: int, n: int) -> str:
    """What the bound means, for a reader."""
    if n == 0:
        return "No randomised run was made, so nothing is known about the violation rate."
    upper = clopper_pearson_upper(k, n)
    runs = "run" if n == 1 else "runs"
    return (
        f"{k} of {n} randomised {runs} violated E_max or left S. With 95 % confidence, the "
        f"probability that a randomised run of this cell does so is at most {100 * upper:.3g} % "
        f"(exact one-sided Clopper-Pearson bound"
        + (f"; with no violation it is 1 - 0.05^(1/{n}))." if k == 0 else ").")
    )


@dataclass(frozen=True)
class TargetOutcome:
    """How a ``stress_until`` run ended."""

    target: float
    reached: bool  # the bound fell below the target
    stopped_by: str  # "target reached", "violation", "sample cap"
    samples_needed: int  # with no violation, for the target
    max_samples: int

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def stress_until(
    cell: Cell,
    target: float,
    *,
    max_samples: int = 2000,
    batch: int | None = None,
    **kw: Any,
) -> tuple[StressResult, TargetOutcome]:
    """Run stress samples in batches until the violation bound is below ``target``, a
    violation appears, or ``max_samples`` have run (module docstring). ``kw`` goes to
    ``isocert.jobs.stress.stress`` (seed, executor, workers, ...; not ``samples``)."""
    from isocert.jobs.stress import stress

    if "samples" in kw or "indices" in kw:
        raise ModelError("stress_until: pass max_samples, not samples or indices")
    if max_samples < 1:
        raise ModelError(f"stress: max_samples = {max_samples}; pass >= 1")
    needed = samples_for(target)
    total = min(needed, max_samples)
    size = batch or max(8, math.ceil(total / 5))
    progress = kw.pop("progress", None)
    results: list[StressResult] = []
    done = 0
    stopped = "sample cap"
    while done < total:
        upto = min(total, done + size)

        def step(k: int, _n: int, base: int = done) -> None:
            if progress is not None:
                progress(base + k, total)

        results.append(stress(cell, samples=total, indices=range(done, upto), progress=step, **kw))
        done = upto
        if any(sample_violates(o) for o in results[-1].outcomes):
            stopped = "violation"
            break
    merged = _merge(results)
    n = len(merged.outcomes)
    k = sum(sample_violates(o) for o in merged.outcomes)
    reached = clopper_pearson_upper(k, n) < target
    if reached:
        stopped = "target reached"
    return merged, TargetOutcome(target, reached, stopped, needed, max_samples)


def _merge(results: list[StressResult]) -> StressResult:
    first = results[0]
    outcomes = tuple(sorted((o for r in results for o in r.outcomes), key=lambda o: o.index))
    return dataclasses.replace(
        first,
        settings=dataclasses.replace(first.settings, samples=len(outcomes)),
        outcomes=outcomes,
        wall_s=sum(r.wall_s for r in results),
    )
