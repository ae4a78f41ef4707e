import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from planners.geometry import (
    distances,
    insert_waypoints,
    path_clearance,
    point_clearance,
    polyline_length,
    segment_distances,
)

coord = st.floats(-1000, 1000, allow_nan=False)


def test_segment_distance_known_values() -> None:
    a = np.array([[0.0, 0.0]])
    b = np.array([[10.0, 0.0]])
    c = np.array([[5.0, 3.0], [-4.0, 3.0], [13.0, -4.0]])
    np.testing.assert_allclose(segment_distances(a, b, c)[0], [3.0, 5.0, 5.0])


def test_degenerate_segment_is_a_point() -> None:
    a = np.array([[1.0, 1.0]])
    np.testing.assert_allclose(segment_distances(a, a, np.array([[4.0, 5.0]])), [[5.0]])


@settings(max_examples=200)
@given(st.lists(st.tuples(coord, coord), min_size=2, max_size=6), st.tuples(coord, coord))
def test_segment_distance_matches_dense_sampling(
    pts: list[tuple[float, float]], c: tuple[float, float]
) -> None:
    p = np.array(pts)
    center = np.array([c])
    exact = path_clearance(p, center, np.zeros(1))
    t = np.linspace(0, 1, 2001)[:, None]
    dense = np.vstack([p[k] + t * (p[k + 1] - p[k]) for k in range(len(p) - 1)])
    sampled = point_clearance(dense, center, np.zeros(1)).min()
    assert exact <= sampled + 1e-9
    step = np.linalg.norm(np.diff(p, axis=0), axis=1).max() / 2000
    assert sampled - exact <= step + 1e-6


@settings(max_examples=200)
@given(st.lists(st.tuples(coord, coord), min_size=2, max_size=6), st.floats(0.5, 200))
def test_insert_waypoints_keeps_nodes_and_spacing(pts: list[tuple[float, float]], h: float) -> None:
    nodes = np.array(pts)
    w = insert_waypoints(nodes, h)
    assert np.linalg.norm(np.diff(w, axis=0), axis=1).max() <= h + 1e-9
    np.testing.assert_allclose(w[0], nodes[0])
    np.testing.assert_allclose(w[-1], nodes[-1])
    assert abs(polyline_length(w) - polyline_length(nodes)) <= 1e-6 * max(1, polyline_length(nodes))
    for n in nodes:
        assert np.min(np.linalg.norm(w - n, axis=1)) < 1e-9


def _broadcast_distances(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The (K, N, dim) broadcast that segment_distances replaced, as a reference."""
    ab = b - a
    ac = c[None, :, :] - a[:, None, :]
    denom = np.einsum("kd,kd->k", ab, ab)
    t = np.einsum("knd,kd->kn", ac, ab) / np.where(denom > 0.0, denom, 1.0)[:, None]
    t = np.clip(np.where(denom[:, None] > 0.0, t, 0.0), 0.0, 1.0)
    return np.asarray(np.linalg.norm(c[None] - (a[:, None] + t[..., None] * ab[:, None]), axis=2))


def test_per_coordinate_forms_equal_the_broadcast_ones_bit_for_bit() -> None:
    # validity verdicts sit on CLEARANCE_TOL: the fast forms must not move them by one ulp
    rng = np.random.default_rng(3)
    for k in range(200):
        dim = 2 if k % 4 else 3
        a = rng.uniform(-10.0, 2000.0, (int(rng.integers(1, 20)), dim))
        b = a + rng.normal(0.0, 300.0, a.shape) * (rng.random((len(a), 1)) > 0.2)  # some zero
        c = rng.uniform(-10.0, 2000.0, (int(rng.integers(1, 60)), dim))
        r = rng.uniform(1.0, 150.0, len(c))
        np.testing.assert_array_equal(segment_distances(a, b, c), _broadcast_distances(a, b, c))
        near = np.linalg.norm(a[:, None, :] - c[None, :, :], axis=2) - r[None, :]
        np.testing.assert_array_equal(point_clearance(a, c, r), near.min(axis=1))
        steps = np.linalg.norm(np.diff(a, axis=0), axis=1)
        assert polyline_length(a) == float(steps.sum())
        if len(a) > 1:
            dense = insert_waypoints(a, 7.0)
            pieces = np.maximum(np.ceil(steps / 7.0), 1).astype(np.int64)
            seg = np.repeat(np.diff(a, axis=0), pieces, axis=0)
            starts = np.repeat(a[:-1], pieces, axis=0)
            frac = np.concatenate([np.arange(p) / p for p in pieces])
            np.testing.assert_array_equal(dense[:-1], starts + frac[:, None] * seg)
            np.testing.assert_array_equal(dense[-1], a[-1])


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.tuples(coord, coord, coord), min_size=0, max_size=30),
    st.tuples(coord, coord, coord),
    st.sampled_from([2, 3]),
)
def test_distances_are_linalg_norm_to_the_bit(
    points: list[tuple[float, float, float]], p: tuple[float, float, float], dim: int
) -> None:
    pts = np.array(points, dtype=np.float64).reshape(-1, 3)[:, :dim]
    q = np.array(p)[:dim]
    np.testing.assert_array_equal(distances(pts, q), np.linalg.norm(pts - q, axis=1))
    rng = np.random.default_rng(len(points))
    scaled = pts * 10.0 ** rng.uniform(-8, 8)  # far from the integers the floats draw near
    np.testing.assert_array_equal(distances(scaled, q), np.linalg.norm(scaled - q, axis=1))
