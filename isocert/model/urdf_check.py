"""Reading a URDF safely and checking it before Pinocchio or PyBullet see it.

Pinocchio (urdfdom) prints an error for a malformed number (``<mass value="8,393"/>``) and
goes on without that link's inertial, and PyBullet reads "8,393" as 8: the robot's mass,
hence m_r and v_PFL, would silently change. So isocert checks the XML itself:

- the file is a regular file of at most ``MAX_URDF_BYTES``, well-formed XML without a
  DOCTYPE (no entity declarations: no "billion laughs" expansion, no external entities);
- every numeric attribute isocert or the simulators read (origins, axes, masses, inertias,
  geometry sizes, mesh scales, dynamics) is a plain decimal number (``8.393``, ``-1e-3``;
  no ``,``, ``nan``, ``inf`` or ``_``) with the right count of values; it is written back
  in canonical form, so that Pinocchio reads exactly the value checked;
- link and joint names hold no control or format characters;
- masses are in [0, ``MAX_LINK_MASS_KG``] kg and the diagonal inertias >= 0 kg m^2;
- every ``<mesh filename>`` names an existing regular file, looked up the way PyBullet
  does: ``package://`` and ``file://`` dropped, then relative to the URDF's folder or one
  of its parents.

``check_urdf`` returns the total mass (kg), which ``RobotModel.from_urdf`` compares with
the model Pinocchio built: any link dropped on the way is an error, not a lighter robot.
"""

from __future__ import annotations

import math
import os
import re
import stat
import unicodedata
import xml.etree.ElementTree as ET
import xml.parsers.expat as expat
from pathlib import Path

from isocert.errors import UrdfError

#: Largest URDF file read (bytes); the bundled ones are below 100 kB.
MAX_URDF_BYTES = 16 << 20
#: Heaviest link accepted (kg): a collaborative robot's links weigh a few kg.
MAX_LINK_MASS_KG = 1e4

_CONTROL = frozenset({"Cc", "Cf", "Cs", "Zl", "Zp"})
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")

#: element tag -> attribute -> number of values. Elements are checked wherever they appear
#: under a <link> or <joint> (origins of visuals, collisions, inertials and joints).
_NUMERIC: dict[str, dict[str, int]] = {
    "origin": {"xyz": 3, "rpy": 3},
    "axis": {"xyz": 3},
    "mass": {"value": 1},
    "inertia": {k: 1 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
    "box": {"size": 3},
    "cylinder": {"radius": 1, "length": 1},
    "capsule": {"radius": 1, "length": 1},
    "sphere": {"radius": 1},
    "mesh": {"scale": 3},
    "dynamics": {"damping": 1, "friction": 1},
}
_NON_NEGATIVE = {("inertia", "ixx"), ("inertia", "iyy"), ("inertia", "izz")}
_NON_NEGATIVE |= {("cylinder", "radius"), ("cylinder", "length"), ("sphere", "radius")}
_NON_NEGATIVE |= {("capsule", "radius"), ("capsule", "length"), ("box", "size")}


def read_urdf(urdf: Path) -> ET.Element:
    """Parse a URDF file (regular file, size cap, no DOCTYPE); UrdfError otherwise."""
    data = _read_bytes(urdf)
    scanner = expat.ParserCreate()

    def refuse(*_: object) -> None:
        raise UrdfError(
            f"{urdf}: has a <!DOCTYPE> or entity declaration; a URDF needs none and isocert "
            f"refuses them (entity expansion); remove it"
        )

    scanner.StartDoctypeDeclHandler = refuse
    scanner.EntityDeclHandler = refuse
    try:
        scanner.Parse(data, True)
        root = ET.fromstring(data)
    except (expat.ExpatError, ET.ParseError) as exc:
        raise UrdfError(f"cannot read URDF {urdf}: not well-formed XML ({exc})") from None
    if root.tag != "robot":
        raise UrdfError(f"{urdf} is not a URDF: its root element is <{root.tag}>, not <robot>")
    return root


def _read_bytes(urdf: Path) -> bytes:
    try:
        fd = os.open(urdf, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except (OSError, ValueError) as exc:  # ValueError: a NUL byte in the path
        reason = getattr(exc, "strerror", None) or type(exc).__name__
        raise UrdfError(f"cannot read URDF {urdf}: {reason}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise UrdfError(f"cannot read URDF {urdf}: not a regular file")
        if info.st_size > MAX_URDF_BYTES:
            raise UrdfError(
                f"cannot read URDF {urdf}: {info.st_size} bytes, more than the "
                f"{MAX_URDF_BYTES} a URDF may have"
            )
        with os.fdopen(fd, "rb", closefd=False) as fh:
            data = fh.read(MAX_URDF_BYTES + 1)
    except OSError as exc:
        raise UrdfError(f"cannot read URDF {urdf}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    if len(data) > MAX_URDF_BYTES:
        raise UrdfError(f"cannot read URDF {urdf}: it grew beyond {MAX_URDF_BYTES} bytes")
    return data


def check_urdf(root: ET.Element, urdf: Path) -> float:
    """Check the numbers and meshes of a parsed URDF (module docstring), canonicalising the
    numbers in place. Returns the total mass of its links, kg. Raises UrdfError naming the
    URDF, the link or joint, the element and the value."""
    total = 0.0
    for kind in ("link", "joint"):
        for owner in root.findall(kind):
            name = owner.get("name", "?")
            where = f"{urdf}: {kind} {name!r}"
            bad = next((ch for ch in name if unicodedata.category(ch) in _CONTROL), None)
            if bad is not None or len(name) > 256:
                raise UrdfError(
                    f"{urdf}: {kind} {name[:80]!r}: a name of at most 256 characters without "
                    f"control or format characters (they reach terminals and reports)"
                )
            for element in owner.iter():
                _check_numbers(element, where)
            if kind == "link":
                total += _link_mass(owner, where)
                for mesh in owner.iter("mesh"):
                    _find_mesh(mesh.get("filename", ""), urdf, where)
    return total


def _check_numbers(element: ET.Element, where: str) -> None:
    for attr, count in _NUMERIC.get(element.tag, {}).items():
        text = element.get(attr)
        if text is None:
            continue
        words = text.split()
        shown = f"<{element.tag} {attr}={text[:60]!r}>"
        if len(words) != count or not all(_NUMBER.fullmatch(w) for w in words):
            plural = "a number" if count == 1 else f"{count} numbers separated by spaces"
            raise UrdfError(
                f"{where} has {shown}: expected {plural}, written like 8.393 or -1e-3 "
                f"(a point for decimals; no comma, nan or inf)"
            )
        values = [float(w) for w in words]
        if not all(math.isfinite(v) for v in values):
            raise UrdfError(f"{where} has {shown}: the value is out of range (not finite)")
        if (element.tag, attr) in _NON_NEGATIVE and min(values) < 0.0:
            raise UrdfError(f"{where} has {shown}: the value must be >= 0")
        element.set(attr, " ".join(repr(v) for v in values))


def _link_mass(link: ET.Element, where: str) -> float:
    inertial = link.find("inertial")
    if inertial is None:
        return 0.0
    mass = inertial.find("mass")
    if mass is None or mass.get("value") is None:
        raise UrdfError(
            f"{where} has an <inertial> without <mass value=...>; give the link's mass in kg"
        )
    text = mass.get("value", "nan")
    value = float(text)  # canonical after _check_numbers
    if not 0.0 <= value <= MAX_LINK_MASS_KG:
        raise UrdfError(
            f"{where} has <mass value={text!r}>: a link mass from 0 to {MAX_LINK_MASS_KG:.0f} kg "
            f"is expected"
        )
    return value


def _find_mesh(filename: str, urdf: Path, where: str) -> Path:
    """The file a <mesh filename> names, as PyBullet looks it up; UrdfError if none."""
    name = filename.strip()
    for prefix in ("package://", "model://", "file://"):
        if name.startswith(prefix):
            name = name[len(prefix) :]
            break
    if not name:
        raise UrdfError(f"{where} has a <mesh> without a filename")
    path = Path(name)
    folder = urdf.resolve().parent
    candidates = [path] if path.is_absolute() else [d / path for d in (folder, *folder.parents)]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise UrdfError(
        f"{where}: mesh file {filename[:200]!r} not found (looked in {folder} and its parent "
        f"folders, as PyBullet does); a robot without its meshes has no collision shape"
    )
