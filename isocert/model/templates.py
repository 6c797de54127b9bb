"""``isocert init``: a commented cell file to start from, made from a bundled cell.

The bundled cells ship inside the package (``isocert.cells``); a URDF they reference by a
relative path is copied beside the new cell so that the pair works anywhere.
"""

from __future__ import annotations

import re
from importlib.resources import as_file, files
from pathlib import Path

from isocert.errors import IsocertError
from isocert.files import atomic_write

EXAMPLES = ("ur5_paper", "panda_pick_place")

HEADER = """\
# Written by `isocert init --example {name}`: edit it for your cell.
# Units are SI (m, s, kg, N, N/m, rad). `isocert schema` prints the JSON Schema of this file;
# `isocert validate {file}` checks it; `isocert simulate {file} --report` gives a first report.
"""


class TemplateError(IsocertError):
    """The example or the target path cannot be used."""


def write_example(name: str, path: Path, *, force: bool = False) -> list[Path]:
    """Write the bundled cell ``name`` to ``path`` (and its URDF beside it); returns the files.

    Nothing is overwritten unless ``force``; each file is written whole or not at all.
    """
    if name not in EXAMPLES:
        raise TemplateError(f"unknown example {name!r}; choose one of: {', '.join(EXAMPLES)}")
    if path.exists() and not force:
        raise TemplateError(f"{path} exists; pass --force to overwrite it, or choose another path")
    cells = files("isocert.cells")
    text = (cells / f"{name}.yaml").read_text(encoding="utf-8")
    written = []
    match = re.search(r"^\s*urdf:\s*(\S+)", text, flags=re.MULTILINE)
    if match and "://" not in match.group(1):
        relative = match.group(1)
        target = path.parent / Path(relative).name
        if target.exists() and not force:
            raise TemplateError(f"{target} exists; pass --force to overwrite it")
        with as_file(cells / relative) as source:
            written.append(atomic_write(target, source.read_bytes()))
        text = text.replace(f"urdf: {relative}", f"urdf: {target.name}", 1)
    written.insert(0, atomic_write(path, HEADER.format(name=name, file=path.name) + text))
    return written
