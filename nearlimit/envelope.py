"""The acceleration envelope of the constrained double integrator (paper section III).

Feasible accelerations (u_x, u_y) in the vehicle frame satisfy, paper eqs. (8)-(10):

- the friction ellipse ``(u_x / alpha)^2 + (u_y / beta)^2 <= 1``;
- the polygon ``A [u_x, u_y] <= b``: the paper's two rows bound driving while turning; an
  identified envelope adds two that bound braking while turning (the car's own g-g-v diagram,
  :func:`identification.braking.fit_braking_rows`), at most :data:`POLYGON_ROWS` in all;
- the speed-dependent bounds ``a_min(v0) <= u_x <= a_max(v0)``, polynomials in the initial
  longitudinal speed v0 (coefficients lowest order first);

and the yaw acceleration is tied to the lateral one, ``u_psi = gamma u_y``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from nearlimit.data_files import read_json, write_atomically

POLYGON_ROWS = 4  # the most polygon rows an envelope has; the planners hold this many


class EnvelopeError(ValueError):
    """An envelope file or value that cannot be used."""


@dataclass(frozen=True)
class AccelerationEnvelope:
    """Constraint set of the double integrator's controls, identified at friction ``mu_ref``."""

    alpha: float  # m/s^2, longitudinal semi-axis of the friction ellipse
    beta: float  # m/s^2, lateral semi-axis
    polygon_a: tuple[tuple[float, float], ...]  # A, (m, 2) rows [a_x coefficient, a_y coefficient]
    polygon_b: tuple[float, ...]  # b, (m,) m/s^2, m <= POLYGON_ROWS
    a_min_coeffs: tuple[float, ...]  # a_min(v0) polynomial, m/s^2, lowest order first
    a_max_coeffs: tuple[float, ...]  # a_max(v0) polynomial, m/s^2, lowest order first
    gamma: float  # rad/m, u_psi = gamma u_y
    mu_ref: float = 1.0  # road friction the numbers hold for
    metadata: dict = field(default_factory=dict, compare=False)  # vehicle, tire, samples, seed...

    def __post_init__(self):
        if not (self.alpha > 0 and self.beta > 0 and self.mu_ref > 0):
            raise EnvelopeError(
                f"alpha, beta and mu_ref must be > 0, got {self.alpha}, {self.beta}, {self.mu_ref}"
            )
        if np.shape(self.polygon_a) != (len(self.polygon_b), 2):
            raise EnvelopeError(
                f"polygon A must be (m, 2) with b (m,), got {np.shape(self.polygon_a)} and {len(self.polygon_b)}"
            )
        if len(self.polygon_b) > POLYGON_ROWS:
            raise EnvelopeError(
                f"the polygon has {len(self.polygon_b)} rows; the planners hold at most {POLYGON_ROWS}"
            )
        if not np.all(np.asarray(self.polygon_b, dtype=float) > 0):
            raise EnvelopeError(
                f"polygon b must be > 0 (coasting, u = 0, is feasible), got {self.polygon_b}"
            )

    @property
    def polygon_matrix(self) -> np.ndarray:
        """Polygon matrix A, (m, 2)."""
        return np.asarray(self.polygon_a, dtype=float)

    @property
    def polygon_rhs(self) -> np.ndarray:
        """Polygon right-hand side b, (m,), m/s^2."""
        return np.asarray(self.polygon_b, dtype=float)

    def padded_polygon(self) -> tuple[np.ndarray, np.ndarray]:
        """The polygon as the planners hold it: A (POLYGON_ROWS, 2) and b (POLYGON_ROWS,)
        m/s^2, the rows past the envelope's own reading ``0 u <= 1`` (always met)."""
        rows = len(self.polygon_b)
        matrix = np.zeros((POLYGON_ROWS, 2))
        rhs = np.ones(POLYGON_ROWS)
        matrix[:rows] = self.polygon_matrix
        rhs[:rows] = self.polygon_rhs
        return matrix, rhs

    def tangential_room_lines(self) -> tuple[tuple[tuple[float, float], ...], ...]:
        """What the polygon leaves along u_x at lateral acceleration ``|u_y|``, as lines
        ``room = at_zero - slope |u_y|`` (m/s^2, dimensionless): (the rows bounding u_x >= 0,
        the rows bounding braking -u_x >= 0), each row taken at the sign of u_y that binds it;
        a symmetric pair of rows (+- u_y) gives one line. A side no row bounds has no lines."""
        drive, brake = set(), set()
        for (ax_coefficient, ay_coefficient), rhs in zip(
            self.polygon_a, self.polygon_b, strict=True
        ):
            if ax_coefficient != 0:
                side = drive if ax_coefficient > 0 else brake
                side.add((rhs / abs(ax_coefficient), abs(ay_coefficient) / abs(ax_coefficient)))
        return tuple(sorted(drive)), tuple(sorted(brake))

    def radius_along(self, v0: float, directions: np.ndarray) -> np.ndarray:
        """Distance (n,) m/s^2 from the origin to the envelope's boundary along ``directions``
        (n,) rad (0 = u_x > 0, pi/2 = u_y > 0) at initial speed ``v0`` (m/s): the ellipse, the
        polygon and the a_min / a_max bounds, whichever is nearest."""
        c, s = np.cos(directions), np.sin(directions)
        radius = 1.0 / np.sqrt((c / self.alpha) ** 2 + (s / self.beta) ** 2)
        for row, b in zip(self.polygon_matrix, self.polygon_rhs, strict=True):
            along = row[0] * c + row[1] * s
            radius = np.where(along > 0, np.minimum(radius, b / np.maximum(along, 1e-12)), radius)
        radius = np.where(c > 0, np.minimum(radius, self.a_max(v0) / np.maximum(c, 1e-12)), radius)
        return np.where(c < 0, np.minimum(radius, self.a_min(v0) / np.minimum(c, -1e-12)), radius)

    @property
    def margin_names(self) -> tuple[str, ...]:
        """The names of :meth:`margins`' columns: the ellipse, each polygon row, the bounds."""
        rows = tuple(f"polygon_{k + 1}" for k in range(len(self.polygon_b)))
        return ("ellipse", *rows, "a_min", "a_max")

    def a_min(self, v0):
        """Lower bound of u_x at initial speed v0 (m/s), m/s^2 (paper Fig. 4)."""
        return _horner(self.a_min_coeffs, v0)

    def a_max(self, v0):
        """Upper bound of u_x at initial speed v0 (m/s), m/s^2 (paper Fig. 4)."""
        return _horner(self.a_max_coeffs, v0)

    def scaled(self, mu: float) -> AccelerationEnvelope:
        """The envelope at road friction ``mu``: force-limited terms scale by mu / mu_ref.

        alpha, beta, b, a_min and a_max scale; the polygon's slopes A and gamma do not.
        """
        if not mu > 0:
            raise EnvelopeError(f"road friction mu must be > 0, got {mu}")
        k = mu / self.mu_ref
        return replace(
            self,
            alpha=self.alpha * k,
            beta=self.beta * k,
            polygon_b=tuple(float(v) * k for v in self.polygon_b),
            a_min_coeffs=tuple(float(c) * k for c in self.a_min_coeffs),
            a_max_coeffs=tuple(float(c) * k for c in self.a_max_coeffs),
            mu_ref=float(mu),
        )

    def margins(self, controls, v0: float) -> np.ndarray:
        """Margin of each constraint for controls (..., 2) [u_x, u_y] in m/s^2 at speed v0.

        Returns (..., 3 + m) in the order of :attr:`margin_names`: ellipse ``1 - (u_x/alpha)^2 -
        (u_y/beta)^2`` (dimensionless), polygon rows ``b - A u`` and ``u_x - a_min``,
        ``a_max - u_x`` (m/s^2). Negative means violated.
        """
        u = np.asarray(controls, dtype=float)
        ux, uy = u[..., 0], u[..., 1]
        ellipse = 1.0 - (ux / self.alpha) ** 2 - (uy / self.beta) ** 2
        polygon = self.polygon_rhs - u @ self.polygon_matrix.T
        return np.concatenate(
            [
                ellipse[..., None],
                polygon,
                (ux - self.a_min(v0))[..., None],
                (self.a_max(v0) - ux)[..., None],
            ],
            axis=-1,
        )

    def to_dict(self) -> dict[str, Any]:
        """The envelope file's content (docs/design.md, "Envelope file")."""
        return {
            "alpha": self.alpha,
            "beta": self.beta,
            "A": [list(row) for row in self.polygon_a],
            "b": list(self.polygon_b),
            "a_min_coeffs": list(self.a_min_coeffs),
            "a_max_coeffs": list(self.a_max_coeffs),
            "gamma": self.gamma,
            "mu_ref": self.mu_ref,
            "metadata": dict(self.metadata),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<dict>") -> AccelerationEnvelope:
        """Read the envelope file's content; raises :class:`EnvelopeError` naming the field."""
        required = ("alpha", "beta", "A", "b", "a_min_coeffs", "a_max_coeffs", "gamma", "mu_ref")
        missing = [k for k in required if k not in data]
        if missing:
            raise EnvelopeError(f"{source}: missing fields {missing}")
        try:
            return cls(
                alpha=float(data["alpha"]),
                beta=float(data["beta"]),
                polygon_a=tuple((float(r[0]), float(r[1])) for r in data["A"]),
                polygon_b=tuple(float(v) for v in data["b"]),
                a_min_coeffs=tuple(float(c) for c in data["a_min_coeffs"]),
                a_max_coeffs=tuple(float(c) for c in data["a_max_coeffs"]),
                gamma=float(data["gamma"]),
                mu_ref=float(data["mu_ref"]),
                metadata=dict(data.get("metadata", {})),
            )
        except (TypeError, ValueError, IndexError) as err:
            raise EnvelopeError(f"{source}: {err}") from None

    def save(self, path: str | Path) -> None:
        """Write the envelope file (JSON), atomically."""
        write_atomically(path, json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> AccelerationEnvelope:
        """Read an envelope file (JSON)."""
        return cls.from_dict(read_json(path, "envelope file", EnvelopeError), source=str(path))


def _horner(coeffs_lowest_first: tuple[float, ...], x):
    """The polynomial sum_k c_k x^k at x (a float, an array, or a CasADi symbol) by Horner's
    rule: the same value as numpy's ``polyval``, without its array overhead on a float (the
    QSS passes evaluate the bounds once per sample)."""
    result = 0.0
    for c in reversed(coeffs_lowest_first):
        result = result * x + c
    return result


def paper_envelope() -> AccelerationEnvelope:
    """The paper's numbers for its car (section III; docs/design.md "The paper's numbers")."""
    return AccelerationEnvelope(
        alpha=9.4,
        beta=9.0,
        polygon_a=((2.6, 1.0), (2.6, -1.0)),
        polygon_b=(15.3, 15.3),
        a_min_coeffs=(-9.3, -0.013, 0.00072),
        a_max_coeffs=(4.3, -0.009),
        gamma=0.56,
        mu_ref=1.0,
        metadata={"source": "Altche et al. 2017, section III"},
    )


IDENTIFIED_ENVELOPE_FILE = "envelope_bmw320i_mu1.json"


def identified_envelope() -> AccelerationEnvelope:
    """The envelope identified from our plant (BMW 320i, mu = 1), shipped in nearlimit/data."""
    resource = resources.files("nearlimit") / "data" / IDENTIFIED_ENVELOPE_FILE
    return AccelerationEnvelope.from_dict(json.loads(resource.read_text()), source=str(resource))


ENVELOPE_PRESETS = ("identified", "paper")  # the first is the planners' default


def envelope_preset(name: str) -> AccelerationEnvelope:
    """An envelope by name: ``paper`` or ``identified``."""
    presets = {"paper": paper_envelope, "identified": identified_envelope}
    if name not in presets:
        raise EnvelopeError(f"unknown envelope preset {name!r}; choose one of {sorted(presets)}")
    return presets[name]()


def load_envelope(name_or_file: str | Path) -> AccelerationEnvelope:
    """A preset by name (:data:`ENVELOPE_PRESETS`) or an envelope JSON file (the one
    ``nearlimit envelope identify`` writes). Anything else is an :class:`EnvelopeError`
    naming what was given."""
    if str(name_or_file) in ENVELOPE_PRESETS:
        return envelope_preset(str(name_or_file))
    path = Path(name_or_file)
    if not path.is_file():
        raise EnvelopeError(
            f"envelope {str(name_or_file)!r} is neither a preset ({', '.join(ENVELOPE_PRESETS)}) "
            "nor an existing envelope file"
        )
    return AccelerationEnvelope.load(path)
