"""Fourier-descriptor contours: circle, polygon reconstruction, star-shape check."""

from __future__ import annotations

import numpy as np
import pytest

from uavmrta.costs.contour import FourierContour

BETA = np.linspace(0.0, 2.0 * np.pi, 720, endpoint=False)


def test_circle_radius_is_exact_everywhere() -> None:
    c = FourierContour.circle(12.5)
    assert np.array_equal(c.radius_at(BETA), np.full(BETA.shape, 12.5))
    pts = c.point_at(BETA, [100.0, -50.0, 30.0])
    assert pts.shape == (720, 3)
    assert np.allclose(np.hypot(pts[:, 0] - 100.0, pts[:, 1] + 50.0), 12.5)
    assert np.all(pts[:, 2] == 30.0)
    with pytest.raises(ValueError):
        FourierContour.circle(0.0)


def test_square_is_reconstructed_within_tolerance() -> None:
    a = 10.0
    c = FourierContour.from_polygon([(a, a), (-a, a), (-a, -a), (a, -a)])
    true = a / np.maximum(np.abs(np.cos(BETA)), np.abs(np.sin(BETA)))
    err = np.abs(c.radius_at(BETA) - true)
    assert err.max() < 0.03 * a  # the corners, where d(beta) has a kink
    assert err.mean() < 0.005 * a
    assert c.radius_at(0.0) == pytest.approx(a, rel=0.01)
    assert c.radius_at(np.pi / 4) == pytest.approx(a * np.sqrt(2.0), rel=0.03)
    assert c.centroid_offset_xy == pytest.approx((0.0, 0.0), abs=1e-12)


def test_more_harmonics_fit_better_and_winding_does_not_matter() -> None:
    tri = np.array([(0.0, 10.0), (-8.0, -5.0), (9.0, -6.0)])
    coarse = FourierContour.from_polygon(tri, harmonics=8)
    fine = FourierContour.from_polygon(tri, harmonics=64)
    reverse = FourierContour.from_polygon(tri[::-1], harmonics=64)
    assert fine.harmonics == 64
    assert np.allclose(fine.radius_at(BETA), reverse.radius_at(BETA))
    # Every vertex lies on the fine contour (seen from the centroid).
    centroid = tri.mean(axis=0)  # a triangle's area centroid is its vertex mean
    rel = tri - centroid
    beta_v = np.arctan2(rel[:, 1], rel[:, 0])
    fine_err = np.abs(fine.radius_at(beta_v) - np.hypot(rel[:, 0], rel[:, 1]))
    coarse_err = np.abs(coarse.radius_at(beta_v) - np.hypot(rel[:, 0], rel[:, 1]))
    assert fine_err.max() < coarse_err.max()


def test_off_centre_polygon_keeps_its_offset() -> None:
    square = np.array([(0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0)])
    c = FourierContour.from_polygon(square)
    assert c.centroid_offset_xy == pytest.approx((2.0, 2.0))
    m = c.point_at(0.0, [100.0, 200.0])
    assert m == pytest.approx([104.0, 202.0], abs=0.05)
    assert c.reference_point([100.0, 200.0, 7.0]) == pytest.approx([102.0, 202.0, 7.0])


@pytest.mark.parametrize(
    "polygon",
    [
        # A U-shape: rays from its centroid cross the two arms.
        [(0, 0), (10, 0), (10, 10), (8, 10), (8, 2), (2, 2), (2, 10), (0, 10)],
        # A deep notch that leaves the centroid outside the polygon.
        [(0, 0), (10, 0), (10, 10), (5, 1), (0, 10)],
    ],
)
def test_non_star_polygon_is_rejected(polygon: list[tuple[float, float]]) -> None:
    with pytest.raises(ValueError, match="not star-shaped"):
        FourierContour.from_polygon(polygon)


def test_degenerate_polygons_are_rejected() -> None:
    with pytest.raises(ValueError, match="zero area"):
        FourierContour.from_polygon([(0, 0), (1, 1), (2, 2)])
    with pytest.raises(ValueError, match="shape"):
        FourierContour.from_polygon([(0, 0), (1, 1)])


def test_compiled_signature_matches_radius_at() -> None:
    from uavmrta.costs.contour import signature_kernel

    square = FourierContour.from_polygon([[-4.0, -4.0], [4.0, -4.0], [4.0, 4.0], [-4.0, 4.0]])
    padded = np.concatenate([square.coefficients, np.zeros(5, dtype=complex)])
    beta = np.linspace(-7.0, 7.0, 101)
    fast = [signature_kernel(padded, b) for b in beta]
    np.testing.assert_allclose(fast, square.radius_at(beta), rtol=1e-12, atol=1e-12)
    assert signature_kernel(FourierContour.circle(3.0).coefficients, 1.0) == 3.0
