"""Compare two isocert report folders, ignoring what legitimately changes between runs.

A refactor must leave `make demo`'s outputs identical: run the demo on both commits, then

    python tools/democmp.py OLD/reports NEW/reports    # prints differences, exit 1 if any

JSON is compared key by key, text (CSV, HTML, XML, SVG, Markdown) line by line, PNG pixel by
pixel (needs Pillow, which matplotlib installs). Set aside: timestamps, wall times, the random
run id, the checkouts' absolute paths, matplotlib's random SVG ids, and the manifest's file
hashes (they hash files whose volatile parts differ). PDFs are rendered from the HTML.
"""

import json
import re
import sys
from pathlib import Path

VOLATILE = {"created", "wall_time_s", "elapsed_s", "wall_s", "run_id"}
# a checkout's absolute path: <parent of the current folder>/<checkout>/
ROOTS = re.compile(
    r"\d{4}-\d\d-\d\d[T ]\d\d:\d\d:\d\d(\.\d+)?(Z|[+-]\d\d:?\d\d)?"
    r'|timestamp="[^"]*"|time="[^"]*"|\d+(\.\d+)? s wall|wall[^<\n]{0,40}'
)
SVGID = re.compile(r"(id=\"|#|xlink:href=\"#)[a-z][0-9a-f]{9,10}\b")


def norm(x):
    if isinstance(x, dict):
        return {k: norm(v) for k, v in x.items() if k not in VOLATILE}
    if isinstance(x, list):
        return [norm(v) for v in x]
    if isinstance(x, str):
        return ROOTS.sub("<ROOT>/", x)
    return x


TS = re.compile(
    r"\d{4}-\d\d-\d\d[T ]\d\d:\d\d:\d\d(\.\d+)?(Z|[+-]\d\d:?\d\d)?"
    r'|timestamp="[^"]*"|time="[^"]*"|\d+(\.\d+)? s wall|wall[^<\n]{0,40}'
)


def text(p):
    s = TS.sub("<T>", p.read_text(encoding="utf-8", errors="replace"))
    s = ROOTS.sub("<ROOT>/", s)
    return SVGID.sub(r"\1<ID>", s) if p.suffix == ".svg" else s


a, b = Path(sys.argv[1]), Path(sys.argv[2])
fa = {p.relative_to(a) for p in a.rglob("*") if p.is_file()}
fb = {p.relative_to(b) for p in b.rglob("*") if p.is_file()}
bad = 0
for r in sorted((fa ^ fb) - {Path(".gitkeep")}):
    print("only in", "A" if r in fa else "B", r)
    bad += 1
for r in sorted(fa & fb):
    pa, pb = a / r, b / r
    if r.suffix == ".json":
        ja, jb = norm(json.loads(pa.read_text())), norm(json.loads(pb.read_text()))
        if r.name == "manifest.json":  # hashes of files whose volatile parts differ
            ja.pop("files", None)
            jb.pop("files", None)
        if ja != jb:
            bad += 1
            print("DIFF json", r)
            for k in ja.keys() if isinstance(ja, dict) else []:
                if ja.get(k) != (jb.get(k) if isinstance(jb, dict) else None):
                    print("   key", k, str(ja.get(k))[:200], "|", str(jb.get(k))[:200])
    elif r.suffix in {".csv", ".html", ".xml", ".svg", ".md", ".txt"}:
        if text(pa) != text(pb):
            bad += 1
            print("DIFF text", r)
    elif r.suffix in {".png"}:
        try:
            import numpy as np
            from PIL import Image

            ia, ib = np.asarray(Image.open(pa)), np.asarray(Image.open(pb))
            if ia.shape != ib.shape or (np.abs(ia.astype(int) - ib.astype(int)).max() > 0):
                bad += 1
                print("DIFF png", r)
        except ImportError:
            if pa.read_bytes() != pb.read_bytes():
                bad += 1
                print("DIFF png(bytes)", r)
    elif r.suffix == ".pdf":
        pass  # compared via the html it is rendered from
    else:
        if pa.read_bytes() != pb.read_bytes():
            bad += 1
            print("DIFF bytes", r)
print("differences:", bad)
sys.exit(1 if bad else 0)
