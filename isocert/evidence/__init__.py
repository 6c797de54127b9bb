"""From run logs to a verdict: checks, the verdict, the stress statistics, the provenance of
a result and the output folder that holds it."""
