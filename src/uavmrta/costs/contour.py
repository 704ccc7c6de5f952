"""Site contours by Fourier descriptors of the centroid-distance signature d(beta).

The paper (section "Control framework", eq. 8) describes the curve a UAV follows around a site
by its signature d_beta: the distance from the site centre C to the contour point M seen at
bearing beta (angle from the x axis, here east, counter-clockwise). d is 2 pi-periodic, so a
truncated Fourier series holds it compactly and gives a smooth target for any beta, however the
contour was given. A circle is the constant d = r; a polygon is sampled at uniform beta and
transformed by FFT. Only star-shaped contours have a single-valued signature, hence the check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

#: Harmonics kept by default: a square's signature then errs by < 3 % of its half-side at the
#: corners (where d has a kink) and ~0.2 % on average.
DEFAULT_HARMONICS = 32


@dataclass(frozen=True, eq=False)
class FourierContour:
    """A closed planar contour as d(beta) = a_0 + 2 Re(sum_{k=1..K} c_k e^{i k beta}).

    Attributes:
        coefficients: c_0..c_K, complex, metres (c_0 real: the mean distance).
        centroid_offset_xy: the reference point of the signature (the polygon's area centroid)
            relative to the point the contour was given around, metres (east, north); zero for
            a circle or a polygon given around its own centroid.
    """

    coefficients: ComplexArray
    centroid_offset_xy: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        c = np.asarray(self.coefficients, dtype=complex)
        if c.ndim != 1 or c.size < 1:
            raise ValueError("FourierContour needs a 1-D array of at least one coefficient")
        c.setflags(write=False)
        object.__setattr__(self, "coefficients", c)

    @property
    def harmonics(self) -> int:
        """Return K, the number of harmonics kept besides the mean."""
        return int(self.coefficients.size - 1)

    @classmethod
    def circle(cls, radius: float) -> FourierContour:
        """Return a circle of ``radius`` metres around the centre (d = radius for every beta)."""
        if not radius > 0.0:
            raise ValueError(f"circle radius must be > 0 m, got {radius}")
        return cls(np.array([radius], dtype=complex))

    @classmethod
    def from_polygon(
        cls, points_xy: ArrayLike, harmonics: int = DEFAULT_HARMONICS, samples: int | None = None
    ) -> FourierContour:
        """Return the truncated Fourier signature of a polygon, about its area centroid.

        Args:
            points_xy: vertices (east, north) in metres relative to the site centre, shape
                (V, 2), V >= 3, in either winding order, not repeating the first vertex.
            harmonics: K, the number of harmonics kept.
            samples: uniform bearings sampled before the FFT; default max(512, 8 K).

        Raises:
            ValueError: the polygon is degenerate or not star-shaped about its centroid (some
                ray from the centroid would cross the boundary more than once, so d(beta) would
                not be a function).
        """
        pts = np.asarray(points_xy, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 3:
            raise ValueError(f"polygon needs shape (V >= 3, 2), got {pts.shape}")
        if harmonics < 0:
            raise ValueError(f"harmonics must be >= 0, got {harmonics}")
        m = samples if samples is not None else max(512, 8 * harmonics)
        if m < 2 * harmonics + 1:
            raise ValueError(f"{m} samples cannot resolve {harmonics} harmonics")

        centroid, area = _centroid(pts)
        if abs(area) < 1e-9:
            raise ValueError("polygon has zero area")
        if area < 0.0:  # make it counter-clockwise
            pts = pts[::-1]
        rel = pts - centroid
        angles = np.arctan2(rel[:, 1], rel[:, 0])
        steps = np.diff(np.append(angles, angles[0]))
        steps = (steps + np.pi) % (2.0 * np.pi) - np.pi
        if np.any(steps <= 1e-12) or not np.isclose(steps.sum(), 2.0 * np.pi):
            raise ValueError(
                "polygon is not star-shaped about its centroid "
                f"({centroid[0]:.3f}, {centroid[1]:.3f}) m: its vertices do not turn strictly "
                "counter-clockwise around it, so some bearing beta meets the contour more than "
                "once and the centroid-distance signature d(beta) is not defined"
            )

        beta = 2.0 * np.pi * np.arange(m) / m
        d = _ray_distances(rel, angles, beta)
        spectrum = np.fft.rfft(d) / m
        coeffs = spectrum[: harmonics + 1].copy()
        coeffs[0] = coeffs[0].real
        return cls(coeffs, (float(centroid[0]), float(centroid[1])))

    def radius_at(self, beta: ArrayLike) -> FloatArray:
        """Return d(beta), the distance from the reference point at bearing beta, metres.

        ``beta`` is in rad counter-clockwise from east, any shape.
        """
        b = np.asarray(beta, dtype=float)
        c = self.coefficients
        d = np.full(b.shape, c[0].real)
        if c.size > 1:
            k = np.arange(1, c.size)
            d = d + 2.0 * np.real(np.exp(1j * np.multiply.outer(b, k)) @ c[1:])
        return np.asarray(d, dtype=float)

    def point_at(self, beta: ArrayLike, centre: ArrayLike) -> FloatArray:
        """Return the contour point M at bearing beta around a site centre, ENU metres.

        Args:
            beta: bearings, rad counter-clockwise from east, shape (...).
            centre: the site centre C, ENU metres, shape (2,) or (3,) (or broadcastable to
                (..., 2|3)); the up coordinate, if any, is kept (the contour is horizontal).

        Returns:
            M = C + offset + d(beta) (cos beta, sin beta), shape (..., 2|3).
        """
        b = np.asarray(beta, dtype=float)
        c = np.asarray(centre, dtype=float)
        d = self.radius_at(b)
        shape = np.broadcast_shapes((*b.shape, c.shape[-1]), c.shape)
        out = np.array(np.broadcast_to(c, shape), dtype=float)
        out[..., 0] += self.centroid_offset_xy[0] + d * np.cos(b)
        out[..., 1] += self.centroid_offset_xy[1] + d * np.sin(b)
        return out

    def reference_point(self, centre: ArrayLike) -> FloatArray:
        """Return the point the signature is measured from (C plus the centroid offset), ENU m.

        A UAV inspecting the contour faces this point.
        """
        out = np.array(centre, dtype=float)
        out[..., 0] += self.centroid_offset_xy[0]
        out[..., 1] += self.centroid_offset_xy[1]
        return out


@njit(cache=True)
def signature_kernel(coefficients: ComplexArray, beta: float) -> float:  # pragma: no cover
    """Return `FourierContour.radius_at` of one bearing (rad) for numba kernels, metres.

    ``coefficients`` are c_0..c_K; trailing zeros (padding to a common K) change nothing.
    """
    d = coefficients[0].real
    for k in range(1, coefficients.size):
        c = coefficients[k]
        d += 2.0 * (c.real * math.cos(k * beta) - c.imag * math.sin(k * beta))
    return d


def _centroid(pts: FloatArray) -> tuple[FloatArray, float]:
    # Shoelace formula; the signed area is positive for a counter-clockwise polygon.
    x, y = pts[:, 0], pts[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * float(cross.sum())
    if abs(area) < 1e-12:
        return pts.mean(axis=0), area
    cx = float(((x + xn) * cross).sum()) / (6.0 * area)
    cy = float(((y + yn) * cross).sum()) / (6.0 * area)
    return np.array([cx, cy]), area


def _ray_distances(rel: FloatArray, angles: FloatArray, beta: FloatArray) -> FloatArray:
    # The vertices turn strictly counter-clockwise around the origin, so each bearing lies in
    # exactly one edge's angular sector; intersect the ray with that edge's line.
    start = int(np.argmin(angles))
    rel = np.roll(rel, -start, axis=0)
    ang = np.roll(angles, -start)
    ang = ang[0] + np.concatenate([[0.0], np.cumsum(np.diff(ang) % (2.0 * np.pi))])
    b = (beta - ang[0]) % (2.0 * np.pi) + ang[0]
    edge = np.clip(np.searchsorted(ang, b, side="right") - 1, 0, len(ang) - 1)
    p = rel[edge]
    q = rel[(edge + 1) % len(rel)]
    e = q - p
    u = np.stack([np.cos(b), np.sin(b)], axis=1)
    # Ray t u meets p + s e where t = cross(p, e) / cross(u, e).
    num = p[:, 0] * e[:, 1] - p[:, 1] * e[:, 0]
    den = u[:, 0] * e[:, 1] - u[:, 1] * e[:, 0]
    return np.asarray(num / den, dtype=float)
