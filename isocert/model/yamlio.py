"""Reading YAML input files strictly and within bounds (the cell file's first stage).

- Only PyYAML's safe constructors (no Python objects).
- Duplicate mapping keys are refused (PyYAML silently keeps the last one).
- Merge keys (``<<: *base``) are accepted: keys written beside the merge override the merged
  ones, as YAML 1.1 specifies; a key written twice is still refused.
- The file is at most ``MAX_CELL_BYTES`` and a regular file (no FIFO, no /dev/zero).
- Aliases are counted as if expanded: a document with more than ``MAX_YAML_NODES`` nodes after
  expansion (a "billion laughs" alias bomb) or with a recursive alias is refused before any
  Python object is built from it, in time linear in the size of the text.

Every problem is a :class:`CellError` with the file and a short description.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

import yaml

from isocert.errors import CellError

#: Largest cell file read (bytes); a cell is a few kilobytes.
MAX_CELL_BYTES = 1 << 20
#: Most YAML nodes after expanding aliases (a cell has a few hundred).
MAX_YAML_NODES = 100_000

_MERGE_TAG = "tag:yaml.org,2002:merge"


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate mapping keys (merge keys excepted, see module)."""


def _construct_unique_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode) -> dict[Any, Any]:
    seen: set[Any] = set()
    for key_node, _ in node.value:
        if key_node.tag == _MERGE_TAG:
            continue  # flattened by construct_mapping; explicit keys override merged ones
        key = loader.construct_object(key_node, deep=True)  # type: ignore[no-untyped-call]
        mark = key_node.start_mark
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, f"a key must be a plain value, got {type(key).__name__}", mark
            ) from None
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {_short(key)} (line {mark.line + 1})", mark
            )
        seen.add(key)
    return loader.construct_mapping(node, deep=True)


_UniqueKeyLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_unique_mapping
)


def _short(value: Any, limit: int = 60) -> str:
    return _clip(repr(value), limit)


def _clip(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[: limit - 1] + "…"


def expanded_size(root: yaml.Node, limit: int = MAX_YAML_NODES) -> int:
    """Number of nodes of ``root`` with every alias expanded (memoised: linear in the number
    of distinct nodes). Raises ValueError above ``limit`` or on a recursive alias."""
    sizes: dict[int, int] = {}
    on_path: set[int] = set()
    # Iterative post-order walk: a deep document must not exhaust the Python stack.
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            on_path.discard(key)
            total = 1 + sum(sizes[id(c)] for c in _children(node))
            if total > limit:
                raise ValueError(
                    f"more than {limit} values once its aliases are expanded (an alias bomb?); "
                    f"a cell file needs a few hundred"
                )
            sizes[key] = total
            continue
        if key in sizes:
            continue
        if key in on_path:
            raise ValueError("a recursive alias (an anchor used inside itself)")
        on_path.add(key)
        stack.append((node, True))
        for child in _children(node):
            if id(child) in on_path:
                raise ValueError("a recursive alias (an anchor used inside itself)")
            if id(child) not in sizes:
                stack.append((child, False))
    return sizes[id(root)]


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def read_text_file(path: Path, max_bytes: int = MAX_CELL_BYTES) -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes``; CellError otherwise."""
    file = str(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise CellError(file, "", "file not found") from None
    except (OSError, ValueError) as exc:  # ValueError: a NUL byte in the path
        raise CellError(file, "", f"cannot be opened ({_reason(exc)})") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            kind = "a folder" if stat.S_ISDIR(info.st_mode) else "not a regular file"
            raise CellError(file, "", f"a regular file, got {kind}")
        if info.st_size > max_bytes:
            raise CellError(
                file, "", f"at most {max_bytes} bytes, got {info.st_size}: is this a cell file?"
            )
        with os.fdopen(fd, "rb", closefd=False) as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise CellError(file, "", f"cannot be read ({_reason(exc)})") from None
    finally:
        os.close(fd)
    if len(data) > max_bytes:
        raise CellError(file, "", f"at most {max_bytes} bytes (it grew while being read)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CellError(
            file, "", f"cannot be read as UTF-8 text (byte {exc.start} is not UTF-8)"
        ) from None


def _reason(exc: BaseException) -> str:
    return getattr(exc, "strerror", None) or type(exc).__name__


def read_yaml(path: Path) -> Any:
    """Read one YAML document strictly (see the module), raising CellError on any problem."""
    file = str(path)
    text = read_text_file(path)
    loader: _UniqueKeyLoader | None = None
    try:
        loader = _UniqueKeyLoader(text)  # reads (and checks) the first characters already
        node = loader.get_single_node()
        if node is None:
            return None
        expanded_size(node)
        return loader.construct_document(node)
    except (ValueError, TypeError, RecursionError) as exc:  # e.g. `!!float heavy`
        raise CellError(file, "", f"invalid YAML: {_clip(str(exc), 300)}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise CellError(file, "", f"invalid YAML: {where}{_clip(problem, 300)}") from None
    finally:
        if loader is not None:
            loader.dispose()  # type: ignore[no-untyped-call]
