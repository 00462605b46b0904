"""The ground the robot rolls on: flat (the paper's plane), a constant slope, or any smooth profile.

A `Terrain` is the path of the carrier's **centre**, heights h(X) (m) over the horizontal
position X (m), not the ground itself: with rolling without slip the centre moves at R θ̇
along that path whatever its curvature, which is what makes the equations exact
(docs/model.md §11). The ground is the path offset by R towards it; `Terrain.from_ground`
does that offset for a ground given as points.

Every terrain is a piecewise cubic in X that is twice continuously differentiable and
straight beyond its ends: a natural cubic spline (h'' = 0 at both ends) through the given
points, extended by its end tangents. The compiled kernels read it from a float64 row
(`Terrain.row`):

======================  ===========================================================
``row[T_KNOTS]``         number of knots n (0: the flat plane, h ≡ 0)
``row[T_CHECK_CONTACT]`` 1 if a step whose normal force turns negative is undone (§11 Contact)
``row[T_HEADER + 5 j:]`` knot j: X_j, then c0..c3 of h = c0 + c1 d + c2 d² + c3 d³, d = X − X_j,
                         valid from X_j to X_{j+1}; the last knot's piece is the straight
                         extension (c2 = c3 = 0), and left of X_0 the path is the line
                         c0 + c1 d of knot 0 (c2 = 0 there, the natural end condition)
======================  ===========================================================
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping

import numpy as np
from numba import njit

__all__ = [
    "Terrain", "T_KNOTS", "T_CHECK_CONTACT", "T_HEADER", "KNOT_FIELDS", "path_shape", "slope_terms",
    "slope_terms_near", "knot_index", "shape_at", "path_profiles", "terrain_matrix",
]

T_KNOTS = 0
T_CHECK_CONTACT = 1
T_HEADER = 2
KNOT_FIELDS = 5

_KERNEL = dict(cache=True, nogil=True, error_model="numpy")  # = dynamics.KERNEL_OPTIONS (dynamics imports this file)
_CURVATURE_SAMPLES = 32  # points per spline piece at which the curvature limit is checked
_DEFAULT_BODY_RADIUS = 0.145  # R of Table I (m), the radius `from_ground` offsets by unless told


# -- kernels --------------------------------------------------------------------------------------


@njit(**_KERNEL)
def knot_index(x, row, hint):
    """The last knot at or left of ``x`` (m), −1 left of the first; ``hint``, a guess (e.g. the last answer).

    A robot moves little between two evaluations, so the hint, or a knot next to it, is almost
    always right; otherwise the knots are searched by bisection.
    """
    n = int(row[T_KNOTS])
    if 0 <= hint < n and row[T_HEADER + KNOT_FIELDS * hint] <= x:
        if hint == n - 1 or x < row[T_HEADER + KNOT_FIELDS * (hint + 1)]:
            return hint
        if hint + 1 == n - 1 or x < row[T_HEADER + KNOT_FIELDS * (hint + 2)]:
            return hint + 1
    elif 0 < hint < n and row[T_HEADER + KNOT_FIELDS * (hint - 1)] <= x:
        return hint - 1
    if n == 0 or x < row[T_HEADER]:
        return -1
    lo = 0
    hi = n - 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if row[T_HEADER + KNOT_FIELDS * mid] <= x:
            lo = mid
        else:
            hi = mid - 1
    return lo


@njit(**_KERNEL)
def shape_at(x, row, j):
    """(h, h', h'') at ``x`` (m) from knot ``j`` = `knot_index` (x, row, ...): height (m), slope, h'' (1/m)."""
    if row[T_KNOTS] == 0.0:
        return 0.0, 0.0, 0.0
    if j < 0:  # straight extension on the left
        d = x - row[T_HEADER]
        return row[T_HEADER + 1] + row[T_HEADER + 2] * d, row[T_HEADER + 2], 0.0
    k = T_HEADER + KNOT_FIELDS * j
    d = x - row[k]
    c1 = row[k + 2]
    c2 = row[k + 3]
    c3 = row[k + 4]
    h = row[k + 1] + d * (c1 + d * (c2 + d * c3))
    dh = c1 + d * (2.0 * c2 + 3.0 * c3 * d)
    ddh = 2.0 * c2 + 6.0 * c3 * d
    return h, dh, ddh


@njit(**_KERNEL)
def path_shape(x, row):
    """(h, h', h'') of the centre path at horizontal position ``x`` (m): height (m), slope, curvature term (1/m)."""
    return shape_at(x, row, knot_index(x, row, -1))


@njit(inline="always", **_KERNEL)
def slope_terms_near(x, row, radius, hint):
    """`slope_terms` at ``x``, starting the knot search at ``hint``; also returns the knot found (the next hint)."""
    if row[T_KNOTS] == 0.0:
        return 0.0, 1.0, 0.0, -1
    j = knot_index(x, row, hint)
    _, dh, ddh = shape_at(x, row, j)
    cos_a = 1.0 / math.sqrt(1.0 + dh * dh)
    return dh * cos_a, cos_a, radius * ddh * cos_a * cos_a * cos_a, j


@njit(**_KERNEL)
def slope_terms(x, row, radius):
    """(sin α, cos α, α') at ``x``: the path's slope angle α = atan h'(X) and α' = dα/dθ = R κ, docs/model.md §11.

    κ = h'' / (1 + h'²)^(3/2) is the centre path's curvature (1/m), ``radius`` the carrier's R (m).
    """
    sin_a, cos_a, alpha_rate, _ = slope_terms_near(x, row, radius, -1)
    return sin_a, cos_a, alpha_rate


@njit(**_KERNEL)
def _path_profiles(rows, xs, out):
    for i in range(xs.shape[0]):
        for k in range(xs.shape[1]):
            h, dh, ddh = path_shape(xs[i, k], rows[i])
            out[i, k, 0] = h
            out[i, k, 1] = dh
            out[i, k, 2] = ddh


def path_profiles(rows: np.ndarray, xs: np.ndarray) -> np.ndarray:
    """(N, k, 3) array of (h, h', h'') of robot i's terrain row ``rows[i]`` at the positions ``xs[i]`` (N, k) (m)."""
    xs = np.ascontiguousarray(np.asarray(xs, dtype=np.float64))
    out = np.empty(xs.shape + (3,))
    _path_profiles(np.ascontiguousarray(rows), xs, out)
    return out


def terrain_matrix(terrains, capacity: int | None = None) -> np.ndarray:
    """The (len(terrains), width) matrix of their kernel rows, padded to ``capacity`` knots (default: the most)."""
    terrains = list(terrains)
    capacity = max((t.num_knots for t in terrains), default=0) if capacity is None else capacity
    return np.stack([t.row(capacity) for t in terrains])


# -- the terrain value -----------------------------------------------------------------------------


def _finite_vector(name: str, values) -> np.ndarray:
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"terrain {name} must be a sequence of numbers, got {values!r}") from None
    if array.ndim != 1:
        raise ValueError(f"terrain {name} must be one-dimensional, got shape {array.shape}")
    bad = np.flatnonzero(~np.isfinite(array))
    if bad.size:
        raise ValueError(f"terrain {name}[{bad[0]}] is {array[bad[0]]!r}; every value must be finite")
    return array


def _check_points(x, h, x_name: str, h_name: str) -> tuple[np.ndarray, np.ndarray]:
    x = _finite_vector(x_name, x)
    h = _finite_vector(h_name, h)
    if x.size < 2:
        raise ValueError(f"terrain {x_name} needs at least 2 points, got {x.size}")
    if h.size != x.size:
        raise ValueError(f"terrain {x_name} and {h_name} must have the same length, got {x.size} and {h.size}")
    steps = np.diff(x)
    bad = np.flatnonzero(steps <= 0.0)
    if bad.size:
        j = int(bad[0])
        raise ValueError(f"terrain {x_name} must be strictly increasing, but {x_name}[{j + 1}] = {x[j + 1]!r} "
                         f"follows {x_name}[{j}] = {x[j]!r}")
    return x, h


def _natural_spline(x: np.ndarray, h: np.ndarray):
    from scipy.interpolate import CubicSpline

    return CubicSpline(x, h, bc_type="natural", extrapolate=True)


def _dense(x: np.ndarray, per_interval: int) -> np.ndarray:
    """``x`` with ``per_interval`` − 1 evenly spaced points inserted in every interval."""
    t = np.linspace(0.0, 1.0, per_interval, endpoint=False)
    inner = (x[:-1, None] + np.diff(x)[:, None] * t[None, :]).reshape(-1)
    return np.append(inner, x[-1])


class Terrain:
    """The path of the carrier's centre, heights h(X) over horizontal positions X (m), docs/model.md §11.

    Build one with `flat` (the paper's plane, the default of every env), `slope` (a constant
    angle, radians, positive uphill in the main direction), `profile` (the centre path through
    points) or `from_ground` (the ground through points, offset by R). A terrain is an
    immutable value: it compares equal to another built from the same arguments, hashes, and
    has `to_dict` / `coerce` for configs (``{"slope": 0.1}``, ``{"profile": {"x": [...], "h": [...]}}``).

    ``check_contact``: end a step in which the normal force would turn negative (the carrier
    would leave the ground), docs/model.md §11 Contact. On by default, except on the flat
    plane, which stays exactly the paper's model (its circulating core can lift the carrier
    for moments at high torque; ``info["normal_force"]`` shows it). Pass it to change that.

    Attributes: ``kind`` ("flat", "slope", "profile", "ground"), ``knots`` (n,) X of the spline
    knots (m), ``coefficients`` (n, 4) of each piece, ``check_contact``, ``min_curvature`` (the
    centre path's lowest signed curvature κ, 1/m; negative where it is convex), and for
    ``"ground"`` the ``body_radius`` R (m) it was offset by.
    """

    __slots__ = ("kind", "knots", "coefficients", "check_contact", "min_curvature", "body_radius", "_spec",
                 "_digest")

    def __init__(self, kind: str, knots: np.ndarray, coefficients: np.ndarray, check_contact: bool, spec: dict,
                 body_radius: float | None = None):
        knots = np.array(knots, dtype=np.float64).reshape(-1)
        coefficients = np.array(coefficients, dtype=np.float64).reshape(knots.size, 4)
        knots.setflags(write=False)
        coefficients.setflags(write=False)
        object.__setattr__(self, "kind", kind)
        object.__setattr__(self, "knots", knots)
        object.__setattr__(self, "coefficients", coefficients)
        object.__setattr__(self, "check_contact", bool(check_contact))
        object.__setattr__(self, "body_radius", body_radius)
        object.__setattr__(self, "_spec", spec)
        object.__setattr__(self, "min_curvature", self._lowest_curvature())
        digest = hashlib.sha256(knots.tobytes() + coefficients.tobytes() + bytes([self.check_contact])).hexdigest()
        object.__setattr__(self, "_digest", digest[:12])

    def __setattr__(self, name, value):
        raise AttributeError("Terrain is immutable; build a new one")

    # -- constructors -------------------------------------------------------------------------------
    @classmethod
    def flat(cls, check_contact: bool = False) -> Terrain:
        """The paper's flat plane, h ≡ 0: every env's default, the model of docs/model.md §2 bit for bit."""
        return cls("flat", np.zeros(0), np.zeros((0, 4)), check_contact, {"flat": {}})

    @classmethod
    def slope(cls, angle: float, check_contact: bool = True) -> Terrain:
        """A constant slope of ``angle`` radians (positive uphill in the main direction), through h(0) = 0."""
        ok = isinstance(angle, (int, float, np.integer, np.floating)) and not isinstance(angle, bool)
        if not ok or not math.isfinite(angle) or abs(angle) >= math.pi / 2:
            raise ValueError(f"terrain slope angle must be a finite number of radians in (-π/2, π/2), got {angle!r}")
        angle = float(angle)
        return cls("slope", np.zeros(1), np.array([[0.0, math.tan(angle), 0.0, 0.0]]), check_contact,
                   {"slope": angle})

    @classmethod
    def profile(cls, x, h, check_contact: bool = True) -> Terrain:
        """The centre path through the points (``x[j]``, ``h[j]``) (m), ``x`` strictly increasing.

        Interpolated by a natural cubic spline (twice continuously differentiable) and extended
        beyond the ends by its end tangents. Raises ``ValueError`` for fewer than 2 points,
        lengths that differ, a value that is not finite, or ``x`` not strictly increasing; a
        path too sharply convex for the carrier is refused when it meets a robot (`check_radius`).
        """
        x, h = _check_points(x, h, "x", "h")
        spline = _natural_spline(x, h)
        c = spline.c  # (4, n - 1), highest power first
        pieces = np.stack([c[3], c[2], c[1], c[0]], axis=1)
        end = np.array([[h[-1], float(spline(x[-1], 1)), 0.0, 0.0]])
        return cls("profile", x, np.concatenate([pieces, end]), check_contact,
                   {"profile": {"x": x.tolist(), "h": h.tolist()}})

    @classmethod
    def from_ground(cls, x, y, body_radius: float | None = None, check_contact: bool = True,
                    samples_per_interval: int = 8) -> Terrain:
        """The centre path of a carrier of radius ``body_radius`` (m; default Table I's 0.145) on a ground.

        The ground runs through the points (``x[j]``, ``y[j]``) (m), interpolated as in `profile`;
        the centre path is its offset by R along the ground's normal, taken at
        ``samples_per_interval`` points per interval and interpolated again. A ground with a dip
        whose curvature radius is R or less (a bump sharper than the carrier: it would touch
        the ground at two points) raises ``ValueError`` naming where.
        """
        radius = _DEFAULT_BODY_RADIUS if body_radius is None else body_radius
        if not (isinstance(radius, (int, float)) and math.isfinite(radius) and radius > 0):
            raise ValueError(f"terrain body_radius must be a finite number > 0 (m), got {body_radius!r}")
        if not (isinstance(samples_per_interval, int) and samples_per_interval >= 1):
            raise ValueError(f"terrain samples_per_interval must be an integer >= 1, got {samples_per_interval!r}")
        x, y = _check_points(x, y, "ground x", "ground y")
        ground = _natural_spline(x, y)
        u = _dense(x, samples_per_interval)
        slope, bend = ground(u, 1), ground(u, 2)
        norm = np.sqrt(1.0 + slope * slope)
        kappa = bend / norm**3
        sharp = np.flatnonzero(kappa * radius >= 1.0)
        if sharp.size:
            j = int(sharp[np.argmax(kappa[sharp])])
            raise ValueError(
                f"terrain ground has a dip at x = {u[j]:.4g} m with curvature radius {1.0 / kappa[j]:.4g} m, not "
                f"more than the carrier's radius {radius:g} m: the carrier would touch it at two points"
            )
        centre_x = u - radius * slope / norm
        centre_h = ground(u) + radius / norm
        made = cls.profile(centre_x, centre_h, check_contact)
        spec = {"ground": {"x": x.tolist(), "y": y.tolist(), "body_radius": float(radius),
                           "samples_per_interval": samples_per_interval}}
        return cls("ground", made.knots, made.coefficients, check_contact, spec, body_radius=float(radius))

    @classmethod
    def coerce(cls, value) -> Terrain:
        """A `Terrain` from itself, None or ``"flat"``, or a mapping of `to_dict`'s form.

        Mappings: ``{"flat": {}}``, ``{"slope": angle}``, ``{"profile": {"x": [...], "h": [...]}}``,
        ``{"ground": {"x": [...], "y": [...], "body_radius": R}}``, each optionally with
        ``"check_contact": bool``.
        """
        if isinstance(value, cls):
            return value
        if value is None or value == "flat":
            return cls.flat()
        if not isinstance(value, Mapping):
            raise ValueError(f"terrain must be a Terrain, 'flat' or a dict such as {{'slope': 0.1}}, got {value!r}")
        spec = dict(value)
        extra = {}
        if "check_contact" in spec:
            extra["check_contact"] = bool(spec.pop("check_contact"))
        kinds = sorted(spec)
        if len(kinds) != 1 or kinds[0] not in ("flat", "slope", "profile", "ground"):
            raise ValueError(f"terrain dict must have exactly one of the keys flat, slope, profile, ground "
                             f"(and optionally check_contact), got keys {sorted(value)}")
        kind = kinds[0]
        args = spec[kind]
        try:
            if kind == "flat":
                return cls.flat(**extra)
            if kind == "slope":
                return cls.slope(args, **extra)
            if not isinstance(args, Mapping):
                raise TypeError
            if kind == "profile":
                return cls.profile(args["x"], args["h"], **extra)
            options = {k: args[k] for k in ("body_radius", "samples_per_interval") if k in args}
            return cls.from_ground(args["x"], args["y"], **options, **extra)
        except (KeyError, TypeError):
            need = "x and h" if kind == "profile" else "x and y (and optionally body_radius)"
            raise ValueError(f"terrain {kind!r} needs a dict of {need}, got {args!r}") from None

    # -- what it is ----------------------------------------------------------------------------------
    @property
    def is_flat(self) -> bool:
        """True for the flat plane h ≡ 0."""
        return self.knots.size == 0

    @property
    def num_knots(self) -> int:
        return int(self.knots.size)

    def to_dict(self) -> dict:
        """A JSON-ready dict that `coerce` turns back into this terrain."""
        out = json.loads(json.dumps(self._spec))
        default_check = self.kind != "flat"
        if self.check_contact != default_check:
            out["check_contact"] = self.check_contact
        return out

    def row(self, capacity: int | None = None) -> np.ndarray:
        """The float64 kernel row (see the module docstring), padded with zeros to ``capacity`` knots."""
        n = self.num_knots
        capacity = n if capacity is None else int(capacity)
        if capacity < n:
            raise ValueError(f"a terrain of {n} knots does not fit a row of {capacity}")
        out = np.zeros(T_HEADER + KNOT_FIELDS * capacity)
        out[T_KNOTS] = n
        out[T_CHECK_CONTACT] = 1.0 if self.check_contact else 0.0
        if n:
            block = out[T_HEADER:T_HEADER + KNOT_FIELDS * n].reshape(n, KNOT_FIELDS)
            block[:, 0] = self.knots
            block[:, 1:] = self.coefficients
        return out

    def shape(self, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(h, h', h'') at horizontal positions ``x`` (m), arrays of the shape of ``x``."""
        x = np.asarray(x, dtype=np.float64)
        flat = x.reshape(1, -1)
        values = path_profiles(self.row()[None, :], flat)[0]
        return tuple(values[:, k].reshape(x.shape) for k in range(3))

    def height(self, x) -> np.ndarray:
        """h(X), the height of the carrier's centre (m) at horizontal positions ``x`` (m)."""
        return self.shape(x)[0]

    def slope_angle(self, x) -> np.ndarray:
        """α = atan h′(X) (rad), positive uphill in the main direction."""
        return np.arctan(self.shape(x)[1])

    def curvature(self, x) -> np.ndarray:
        """κ = h″ / (1 + h′²)^(3/2) (1/m): positive where the path is concave (a valley), negative on a hilltop."""
        _, dh, ddh = self.shape(x)
        return ddh / (1.0 + dh * dh) ** 1.5

    def ground(self, x, body_radius: float) -> tuple[np.ndarray, np.ndarray]:
        """The ground points (m) under the centre positions ``x``: the path offset by R along its normal."""
        h, dh, _ = self.shape(x)
        norm = np.sqrt(1.0 + dh * dh)
        return np.asarray(x) + body_radius * dh / norm, h - body_radius / norm

    def check_radius(self, body_radius: float) -> None:
        """Raise ``ValueError`` unless a carrier of radius ``body_radius`` (m) fits this path (docs/model.md §11).

        A convex stretch of the centre path with curvature radius R or less has no ground under
        it; a ground terrain must be used with the radius it was offset by.
        """
        if self.body_radius is not None and abs(self.body_radius - body_radius) > 1e-12 * body_radius:
            raise ValueError(f"this ground terrain was offset by body_radius {self.body_radius:g} m, but the robot's "
                             f"body_radius is {body_radius:g} m; build it with Terrain.from_ground(..., "
                             f"body_radius={body_radius:g})")
        if -self.min_curvature * body_radius >= 1.0:
            x = self._sharpest_point()
            raise ValueError(
                f"terrain is too sharply convex for the carrier: near X = {x:.4g} m the centre path's curvature "
                f"radius is {-1.0 / self.min_curvature:.4g} m, not more than the carrier's radius {body_radius:g} m, "
                f"so no ground lies under it"
            )

    def _samples(self) -> np.ndarray:
        if self.num_knots < 2:
            return self.knots.copy()
        return _dense(self.knots, _CURVATURE_SAMPLES)

    def _lowest_curvature(self) -> float:
        x = self._samples()
        if x.size == 0:
            return 0.0
        return float(min(np.min(self.curvature(x)), 0.0))

    def _sharpest_point(self) -> float:
        x = self._samples()
        return float(x[np.argmin(self.curvature(x))])

    # -- value semantics -------------------------------------------------------------------------------
    def __eq__(self, other) -> bool:
        if not isinstance(other, Terrain):
            return NotImplemented
        return (self.kind == other.kind and self.check_contact == other.check_contact
                and np.array_equal(self.knots, other.knots) and np.array_equal(self.coefficients, other.coefficients))

    def __hash__(self) -> int:
        return hash((self.kind, self._digest))

    def __repr__(self) -> str:
        contact = "" if self.check_contact == (self.kind != "flat") else f", check_contact={self.check_contact}"
        if self.kind == "flat":
            return f"Terrain.flat({contact.lstrip(', ')})"
        if self.kind == "slope":
            return f"Terrain.slope({self._spec['slope']!r}{contact})"
        what = "profile" if self.kind == "profile" else "from_ground"
        lo, hi = self.knots[0], self.knots[-1]
        return f"Terrain.{what}(<{self.num_knots} knots, X {lo:.4g}..{hi:.4g} m, sha {self._digest}>{contact})"

    def __reduce__(self):
        return (Terrain.coerce, (self.to_dict(),))
