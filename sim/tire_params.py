"""Magic Formula tire coefficients and the TNO ``.tir`` file parser.

Names are the standard Magic Formula / .tir names in lower case (Pacejka 2006, Tire and
Vehicle Dynamics, 2nd ed., section 4.3.2 and Appendix 3). Coefficients the file does not
give are zero and scaling factors one, as the .tir format specifies.
"""

from __future__ import annotations

import dataclasses
import logging
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class TireParams:
    """Steady-state Magic Formula parameters (zero camber, no turn slip), ISO sign convention."""

    fnomin: float = 4000.0  # N, nominal load Fz0
    unloaded_radius: float = 0.313  # m
    longvl: float = 16.67  # m/s, reference speed of the measurements
    # Pure longitudinal slip (Pacejka 2006 4.E9-4.E18)
    pcx1: float = 0.0
    pdx1: float = 0.0
    pdx2: float = 0.0
    pdx3: float = 0.0
    pex1: float = 0.0
    pex2: float = 0.0
    pex3: float = 0.0
    pex4: float = 0.0
    pkx1: float = 0.0
    pkx2: float = 0.0
    pkx3: float = 0.0
    phx1: float = 0.0
    phx2: float = 0.0
    pvx1: float = 0.0
    pvx2: float = 0.0
    # Combined slip, longitudinal (4.E50-4.E57)
    rbx1: float = 0.0
    rbx2: float = 0.0
    rbx3: float = 0.0
    rcx1: float = 0.0
    rex1: float = 0.0
    rex2: float = 0.0
    rhx1: float = 0.0
    # Pure lateral slip (4.E19-4.E30)
    pcy1: float = 0.0
    pdy1: float = 0.0
    pdy2: float = 0.0
    pdy3: float = 0.0
    pey1: float = 0.0
    pey2: float = 0.0
    pey3: float = 0.0
    pey4: float = 0.0
    pey5: float = 0.0
    pky1: float = 0.0
    pky2: float = 0.0
    pky3: float = 0.0
    pky4: float = 2.0  # the .tir default when absent (Pacejka 2006 Table A3.1 gives 2)
    pky5: float = 0.0
    phy1: float = 0.0
    phy2: float = 0.0
    pvy1: float = 0.0
    pvy2: float = 0.0
    pvy3: float = 0.0
    pvy4: float = 0.0
    # Combined slip, lateral (4.E58-4.E67)
    rby1: float = 0.0
    rby2: float = 0.0
    rby3: float = 0.0
    rby4: float = 0.0
    rcy1: float = 0.0
    rey1: float = 0.0
    rey2: float = 0.0
    rhy1: float = 0.0
    rhy2: float = 0.0
    rvy1: float = 0.0
    rvy2: float = 0.0
    rvy3: float = 0.0
    rvy4: float = 0.0
    rvy5: float = 0.0
    rvy6: float = 0.0
    # Scaling factors (4.E7-4.E8): one unless the file says otherwise
    lfzo: float = 1.0
    lcx: float = 1.0
    lmux: float = 1.0
    lex: float = 1.0
    lkx: float = 1.0
    lhx: float = 1.0
    lvx: float = 1.0
    lcy: float = 1.0
    lmuy: float = 1.0
    ley: float = 1.0
    lky: float = 1.0
    lhy: float = 1.0
    lvy: float = 1.0
    lxal: float = 1.0
    lyka: float = 1.0
    lvyka: float = 1.0
    # Keys of the file that this steady-state, zero-camber model does not use, kept verbatim.
    unused: dict = field(default_factory=dict, compare=False)


_MODEL_KEYS = frozenset(f.name for f in dataclasses.fields(TireParams) if f.name != "unused")
# Sections of a .tir file that describe the file itself, not the tire.
_DESCRIPTIVE_SECTIONS = frozenset({"mdi_header", "units"})

_LINE = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(.*?)\s*$")


class TirFileError(ValueError):
    """A .tir file that cannot be read; the message names the file, line and key."""


def _strip_comment(text: str) -> str:
    """Remove a trailing ``$`` or ``!`` comment that is not inside a quoted string."""
    in_quote = False
    for i, ch in enumerate(text):
        if ch == "'":
            in_quote = not in_quote
        elif ch in "$!" and not in_quote:
            return text[:i]
    return text


def _parse_value(raw: str, where: str, key: str) -> float | str:
    raw = raw.strip()
    if raw.startswith("'"):
        if not raw.endswith("'") or len(raw) < 2:
            raise TirFileError(f"{where}: key {key.upper()}: unterminated quoted string {raw!r}")
        return raw[1:-1]
    try:
        return float(raw)
    except ValueError:
        raise TirFileError(f"{where}: key {key.upper()}: expected a number, got {raw!r}") from None


def parse_tir(text: str, source: str = "<string>") -> TireParams:
    """Parse the text of a TNO .tir file into :class:`TireParams`.

    Lines are ``KEY = value`` under ``[SECTION]`` headers; ``$`` and ``!`` start comments.
    Keys the model does not use are kept in ``TireParams.unused``. Raises
    :class:`TirFileError` naming ``source``, the line number and the key on a malformed line,
    a non-numeric model coefficient or a key given twice.
    """
    values: dict[str, float] = {}
    unused: dict[str, float | str] = {}
    section = ""
    for number, line in enumerate(text.splitlines(), start=1):
        where = f"{source}, line {number}"
        body = _strip_comment(line).strip()
        if not body:
            continue
        if body.startswith("["):
            if not body.endswith("]"):
                raise TirFileError(f"{where}: malformed section header {body!r}")
            section = body[1:-1].strip().lower()
            continue
        match = _LINE.match(body)
        if match is None:
            raise TirFileError(f"{where}: expected 'KEY = value', got {body!r}")
        key = match.group(1).lower()
        value = _parse_value(match.group(2), where, key)
        if key in values or key in unused:
            raise TirFileError(f"{where}: key {key.upper()} given twice")
        if key in _MODEL_KEYS and section not in _DESCRIPTIVE_SECTIONS:
            if not isinstance(value, float):
                raise TirFileError(f"{where}: key {key.upper()}: expected a number, got {value!r}")
            values[key] = value
        else:
            unused[key] = value
    if unused:
        logger.debug("%s: keys not used by the steady-state model: %s", source, sorted(unused))
    for key in ("fnomin", "unloaded_radius"):
        if key in values and values[key] <= 0.0:
            raise TirFileError(f"{source}: key {key.upper()} must be > 0, got {values[key]}")
    return TireParams(**values, unused=unused)


def load_tir(path: str | Path) -> TireParams:
    """Read a .tir file from disk (see :func:`parse_tir`)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as err:
        raise TirFileError(f"{path}: cannot read tire file: {err.strerror}") from None
    return parse_tir(text, source=str(path))


def format_tir(params: TireParams, comment: str = "") -> str:
    """Write ``params`` as .tir text that :func:`parse_tir` reads back to equal parameters."""
    lines = ["[MDI_HEADER]", "FILE_TYPE = 'tir'", "FILE_VERSION = 3.0", "FILE_FORMAT = 'ASCII'"]
    if comment:
        lines.append(f"$ {comment}")
    lines += ["[MODEL]", "PROPERTY_FILE_FORMAT = 'PAC2002'", "[PARAMETERS]"]
    for f in dataclasses.fields(params):
        if f.name == "unused":
            continue
        lines.append(f"{f.name.upper():<16}= {getattr(params, f.name)!r}")
    return "\n".join(lines) + "\n"


def default_tire() -> TireParams:
    """The 205/60R15 91V tire of Pacejka 2006 Table A3.1, shipped in sim/data."""
    resource = resources.files("sim") / "data" / "pacejka2006_205_60R15.tir"
    return parse_tir(resource.read_text(encoding="utf-8"), source=str(resource))
