"""Contact kernels: point-in-polygon, closest edge and the contact response, each
against geometry computed independently in the test."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.path import Path

from squishy_env.physics import builders, contacts
from squishy_env.physics.contacts import CONTACT_SKIN
from tests.physics import helpers as H

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
L_SHAPE = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0]])


def _star(points: int = 5, outer: float = 1.0, inner: float = 0.4) -> np.ndarray:
    angles = np.pi / 2 + np.pi * np.arange(2 * points) / points
    radii = np.where(np.arange(2 * points) % 2 == 0, outer, inner)
    return np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1) + np.array(
        [0.1, -0.2]
    )


STAR = _star()
COMB = np.array(  # a deeply concave comb with three teeth
    [
        [0, 0],
        [5, 0],
        [5, 3],
        [4, 3],
        [4, 1],
        [3, 1],
        [3, 3],
        [2, 3],
        [2, 1],
        [1, 1],
        [1, 3],
        [0, 3],
    ],
    dtype=np.float64,
)
POLYGONS = {"square": SQUARE, "L": L_SHAPE, "star": STAR, "comb": COMB}


def _inside(point, loop) -> bool:
    return bool(contacts.point_in_polygon(float(point[0]), float(point[1]), loop, len(loop)))


def _segment_distances(points: np.ndarray, loop: np.ndarray):
    """Distance and parameter of each point's closest point on each edge, (N, n)."""
    a = loop[None, :, :]
    e = np.roll(loop, -1, axis=0)[None, :, :] - a
    rel = points[:, None, :] - a
    t = np.clip((rel * e).sum(axis=2) / (e * e).sum(axis=2), 0.0, 1.0)
    d = np.linalg.norm(rel - t[:, :, None] * e, axis=2)
    return d, t


# --- point in polygon ------------------------------------------------------------------


@pytest.mark.parametrize("name", POLYGONS)
def test_point_in_polygon_agrees_with_matplotlib_away_from_the_boundary(name):
    loop = POLYGONS[name]
    rng = np.random.default_rng(10)
    low, high = loop.min(axis=0) - 0.3, loop.max(axis=0) + 0.3
    points = rng.uniform(low, high, (4000, 2))
    # Include rays that run exactly through vertices and along horizontal edges.
    at_vertex_heights = np.stack(
        [rng.uniform(low[0], high[0], 4 * len(loop)), np.repeat(loop[:, 1], 4)], axis=1
    )
    points = np.vstack([points, at_vertex_heights])
    distance, _ = _segment_distances(points, loop)
    points = points[distance.min(axis=1) > 1e-6]
    expected = Path(loop, closed=False).contains_points(points, radius=0.0)
    got = np.array([_inside(p, loop) for p in points])
    assert 0.1 < expected.mean() < 0.9  # both answers are well represented
    np.testing.assert_array_equal(got, expected)


def test_point_in_polygon_known_answers_on_the_l_shape():
    inside = [(0.5, 0.5), (1.5, 0.5), (0.5, 1.5), (0.5, 1.0), (0.25, 0.999)]
    outside = [(1.5, 1.5), (1.1, 1.9), (-0.5, 1.0), (2.5, 0.5), (0.5, 2.5), (3.0, 1.0)]
    assert all(_inside(p, L_SHAPE) for p in inside)
    assert not any(_inside(p, L_SHAPE) for p in outside)


def test_point_in_polygon_is_half_open_on_a_square():
    # Closed on the bottom and left sides, open on the top and right sides:
    # [0, 1) x [0, 1) for the unit square, vertices included.
    for x in (0.0, 0.25, 0.5, 1.0):
        for y in (0.0, 0.25, 0.5, 1.0):
            assert _inside((x, y), SQUARE) == (x < 1.0 and y < 1.0), (x, y)


def _grid_tiles(n: int) -> list[np.ndarray]:
    return [SQUARE + np.array([i, j]) for i in range(n) for j in range(n)]


def _l_tiles() -> list[np.ndarray]:
    """A 4 x 4 square tiled by two L-shapes, two squares and two triangles."""
    return [
        np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=np.float64),
        np.array([[2, 0], [4, 0], [4, 2], [3, 2], [3, 1], [2, 1]], dtype=np.float64),
        np.array([[1, 1], [3, 1], [3, 2], [1, 2]], dtype=np.float64),
        np.array([[0, 2], [3, 2], [3, 4], [0, 4]], dtype=np.float64),
        np.array([[3, 2], [4, 2], [4, 4]], dtype=np.float64),
        np.array([[3, 2], [4, 4], [3, 4]], dtype=np.float64),
    ]


@pytest.mark.parametrize("tiles", [_grid_tiles(3), _l_tiles()], ids=["grid", "L-tiles"])
def test_points_on_shared_edges_and_vertices_are_in_exactly_one_tile(tiles):
    # The half-open rule: polygons that tile a region leave no point of it in none or in
    # two of them, edges and vertices included. These coordinates are exact binary
    # fractions, so the ray-crossing arithmetic is exact too.
    span = np.vstack(tiles).max(axis=0)
    ticks_x = np.arange(0, span[0] * 8) / 8
    ticks_y = np.arange(0, span[1] * 8) / 8
    total_area = np.prod(span)
    assert sum(abs(H.shoelace(t)) for t in tiles) == total_area  # really a tiling
    for x in ticks_x:
        for y in ticks_y:
            owners = sum(_inside((x, y), t) for t in tiles)
            assert owners == 1, (x, y, owners)


def test_points_near_a_shared_slanted_edge_are_in_exactly_one_of_two_triangles():
    rng = np.random.default_rng(11)
    bad = 0
    for _ in range(200):
        a, b = rng.uniform(-1.0, 1.0, (2, 2))
        d = b - a
        normal = np.array([-d[1], d[0]])
        left = np.array([a, b, (a + b) / 2 + rng.uniform(0.2, 1.0) * normal])
        right = np.array([b, a, (a + b) / 2 - rng.uniform(0.2, 1.0) * normal])
        assert H.shoelace(left) > 0 and H.shoelace(right) > 0
        for s in rng.uniform(0.05, 0.95, 20):
            p = a + s * d  # on the shared edge up to rounding; inside the union either way
            bad += _inside(p, left) + _inside(p, right) != 1
    assert bad == 0


# --- closest edge -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("loop", "point", "edge", "t", "distance", "normal"),
    [
        (SQUARE, (0.3, 0.1), 0, 0.3, 0.1, (0, -1)),
        (SQUARE, (0.9, 0.6), 1, 0.6, 0.1, (1, 0)),
        (SQUARE, (0.25, 0.8), 2, 0.75, 0.2, (0, 1)),
        (SQUARE, (0.05, 0.3), 3, 0.7, 0.05, (-1, 0)),
        (SQUARE, (1.5, 0.5), 1, 0.5, 0.5, (1, 0)),  # outside: still the nearest edge
        (SQUARE, (-0.5, -0.5), 0, 0.0, np.sqrt(0.5), (0, -1)),  # clamped to a vertex
        (L_SHAPE, (0.9, 1.5), 3, 0.5, 0.1, (1, 0)),  # the inner edges of the notch
        (L_SHAPE, (1.5, 0.9), 2, 0.5, 0.1, (0, 1)),
        (L_SHAPE, (1.9, 0.3), 1, 0.3, 0.1, (1, 0)),
        (L_SHAPE, (0.4, 1.95), 4, 0.6, 0.05, (0, 1)),
    ],
)
def test_closest_edge_known_answers(loop, point, edge, t, distance, normal):
    k, got_t, got_d, nx, ny = contacts.closest_edge(point[0], point[1], loop, len(loop))
    assert k == edge
    assert got_t == pytest.approx(t, abs=1e-12)
    assert got_d == pytest.approx(distance, abs=1e-12)
    np.testing.assert_allclose([nx, ny], normal, atol=1e-12)


@pytest.mark.parametrize("name", POLYGONS)
def test_closest_edge_matches_brute_force_with_outward_normals(name):
    loop = POLYGONS[name]
    rng = np.random.default_rng(12)
    low, high = loop.min(axis=0), loop.max(axis=0)
    points = rng.uniform(low - 0.2, high + 0.2, (600, 2))
    distance, param = _segment_distances(points, loop)
    path = Path(loop, closed=False)
    checked = 0
    for p, d, t in zip(points, distance, param, strict=True):
        order = np.argsort(d)
        if d[order[1]] - d[order[0]] < 1e-9:
            continue  # a tie (near a vertex or a medial axis): either edge is right
        k, got_t, got_d, nx, ny = contacts.closest_edge(p[0], p[1], loop, len(loop))
        assert k == order[0]
        assert got_t == pytest.approx(t[k], abs=1e-12)
        assert got_d == pytest.approx(d[k], abs=1e-12)
        a, b = loop[k], loop[(k + 1) % len(loop)]
        assert np.hypot(nx, ny) == pytest.approx(1.0, abs=1e-12)
        assert abs(np.dot([nx, ny], b - a)) < 1e-12
        mid = (a + b) / 2
        step = 1e-6 * np.array([nx, ny])
        assert not path.contains_point(mid + step) and path.contains_point(mid - step)
        checked += 1
    assert checked > len(points) // 2


def test_closest_edge_skips_zero_length_edges():
    loop = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    k, t, d, nx, ny = contacts.closest_edge(1.0, 0.5, loop, len(loop))
    assert (k, t, d, nx, ny) == (2, 0.5, 0.0, 1.0, 0.0)  # edge 1 has zero length
    for point in [(1.0, 0.0), (1.0, 0.001), (0.999, 0.0), (1.2, -0.1)]:
        k, *_ = contacts.closest_edge(point[0], point[1], loop, len(loop))
        assert k != 1


# --- contact response ---------------------------------------------------------------------


def _contact_setup(t, masses, angle, depth, rng):
    """Point 0 penetrating the edge (1 -> 2) of a counter-clockwise body by `depth` at
    parameter t, in a frame rotated by `angle`; random velocities."""
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    edge_a, edge_b = np.array([0.0, 0.0]), np.array([1.2, 0.0])
    # The body lies above the edge, so the edge's outward normal is (0, -1) and a point
    # at height +depth above the edge is inside the body by depth.
    point = edge_a + t * (edge_b - edge_a) + [0.0, depth]
    x = np.array([point, edge_a, edge_b]) @ rot.T + rng.normal(0.0, 1.0, 2)
    normal = rot @ np.array([0.0, -1.0])
    v = rng.normal(0.0, 1.0, (3, 2))
    # Make the point approach the edge at 2 m/s relative to the edge's point at t.
    v_edge = (1 - t) * v[1] + t * v[2]
    v[0] += (-2.0 - np.dot(v[0] - v_edge, normal)) * normal
    return x, v, normal


def _relative(x_or_v, t):
    return x_or_v[0] - (1 - t) * x_or_v[1] - t * x_or_v[2]


TS = [0.0, 0.25, 0.5, 0.9, 1.0]
MASS_SETS = [(1.0, 1.0, 1.0), (0.1, 5.0, 0.7), (3.0, 0.2, 0.2)]


@pytest.mark.parametrize("t", TS)
@pytest.mark.parametrize("masses", MASS_SETS)
@pytest.mark.parametrize("restitution", [0.0, 0.3, 1.0])
def test_resolve_contact_restitution_momentum_and_energy(t, masses, restitution):
    rng = np.random.default_rng(13)
    model = H.point_model(masses, restitution_threshold=0.5)
    x, v, normal = _contact_setup(t, masses, angle=rng.uniform(0, 2 * np.pi), depth=0.01, rng=rng)
    m = np.asarray(masses)
    w = 1 / m
    x1, v1 = x.copy(), v.copy()
    impulse, weight = contacts.resolve_contact(
        x1, v1, v1.copy(), model, 0, -1, 0.0, 1, 2, t, normal[0], normal[1], 0.01, restitution
    )
    assert weight == pytest.approx(w[0] + (1 - t) ** 2 * w[1] + t**2 * w[2], rel=1e-14)
    # The constraint C = (x_p - (1 - t) x_i - t x_j) . n goes from -depth to +skin.
    assert np.dot(_relative(x, t), normal) == pytest.approx(-0.01, abs=1e-12)
    assert np.dot(_relative(x1, t), normal) == pytest.approx(CONTACT_SKIN, abs=1e-12)
    # The correction moves along n only, weighted by inverse mass: the centre of mass
    # stays where it was.
    np.testing.assert_allclose(m @ x1, m @ x, atol=1e-12)
    # Relative normal velocity reverses with factor e; the tangential part is untouched.
    vn, vn1 = np.dot(_relative(v, t), normal), np.dot(_relative(v1, t), normal)
    assert vn == pytest.approx(-2.0)
    assert vn1 == pytest.approx(-restitution * vn, abs=1e-12)
    tangent = np.array([-normal[1], normal[0]])
    assert np.dot(_relative(v1, t), tangent) == pytest.approx(np.dot(_relative(v, t), tangent))
    assert impulse == pytest.approx(-(1 + restitution) * vn / weight, rel=1e-12)
    # Momentum is conserved, and kinetic energy drops by exactly (1 - e^2) vn^2 / (2 w).
    np.testing.assert_allclose(m @ v1, m @ v, atol=1e-12)
    ke, ke1 = 0.5 * m @ (v**2).sum(axis=1), 0.5 * m @ (v1**2).sum(axis=1)
    assert ke1 - ke == pytest.approx(-(1 - restitution**2) * vn**2 / (2 * weight), abs=1e-12)


@pytest.mark.parametrize("s", [0.25, 0.5])
@pytest.mark.parametrize("restitution", [0.0, 0.6])
def test_resolve_contact_of_an_edge_point(s, restitution):
    # The point (1 - s) x_0 + s x_3 of an edge (0, 3) inside edge (1, 2): an edge-edge
    # contact. The constraint is the same with the point side spread over two points.
    rng = np.random.default_rng(17)
    masses = np.array([0.4, 2.0, 0.7, 1.3])
    model = H.point_model(masses, restitution_threshold=0.5)
    t = 0.3
    x3, v3, normal = _contact_setup(t, None, angle=0.9, depth=0.01, rng=rng)
    along = np.array([-normal[1], normal[0]]) * 0.3
    x = np.array([x3[0] - s * along, x3[1], x3[2], x3[0] + (1 - s) * along])
    v = np.array([v3[0], v3[1], v3[2], v3[0]])  # the edge point approaches at 2 m/s

    def relative(y):
        return (1 - s) * y[0] + s * y[3] - (1 - t) * y[1] - t * y[2]

    w = 1 / masses
    x1, v1 = x.copy(), v.copy()
    impulse, weight = contacts.resolve_contact(
        x1, v1, v1.copy(), model, 0, 3, s, 1, 2, t, normal[0], normal[1], 0.01, restitution
    )
    assert weight == pytest.approx(
        (1 - s) ** 2 * w[0] + s**2 * w[3] + (1 - t) ** 2 * w[1] + t**2 * w[2], rel=1e-14
    )
    assert np.dot(relative(x), normal) == pytest.approx(-0.01, abs=1e-12)
    assert np.dot(relative(x1), normal) == pytest.approx(CONTACT_SKIN, abs=1e-12)
    np.testing.assert_allclose(masses @ x1, masses @ x, atol=1e-12)
    np.testing.assert_allclose(masses @ v1, masses @ v, atol=1e-12)
    assert np.dot(relative(v), normal) == pytest.approx(-2.0)
    assert np.dot(relative(v1), normal) == pytest.approx(2.0 * restitution, abs=1e-12)
    ke = 0.5 * masses @ (v**2).sum(axis=1)
    ke1 = 0.5 * masses @ (v1**2).sum(axis=1)
    assert ke1 - ke == pytest.approx(-(1 - restitution**2) * 4.0 / (2 * weight), abs=1e-12)
    assert impulse == pytest.approx((1 + restitution) * 2.0 / weight, rel=1e-12)


def _edge_through_edge_world():
    """A unit square moving right at 2 m/s whose right edge, in one 0.01 s substep,
    passes x = 0.9, the left edge of a triangle taller than the square and narrowing
    so fast that the square's right corners stay outside it: after the substep the
    edges cross with every vertex of both bodies outside the other. Only the body
    contacts run."""
    square = [(-0.11, 0.0), (0.89, 0.0), (0.89, 1.0), (-0.11, 1.0)]
    triangle = [(0.9, -0.01), (1.4, 0.5), (0.9, 1.01)]
    spec = H.scene(
        [
            H.polygon("square", square, mass=1.0, velocity=[2.0, 0.0], restitution=0.0),
            H.polygon("triangle", triangle, mass=1.0, restitution=0.0),
        ],
        effects=["body_contacts"],
        dt=0.01,
        substeps=1,
    )
    return H.build(spec)


def test_an_edge_through_an_edge_is_pushed_back():
    world = _edge_through_edge_world()
    state = world.initial_state()
    square, triangle = H.outline_of(world, "square"), H.outline_of(world, "triangle")
    moved = state.positions[0].copy()
    moved[square] += [0.02, 0.0]  # where the substep takes the square
    for a, b in ((square, triangle), (triangle, square)):
        for p in moved[a]:
            assert not contacts.point_in_polygon(p[0], p[1], moved[b].copy(), len(b))
    assert contacts.point_in_polygon(0.91, 0.5, moved[triangle].copy(), 3)

    momentum = H.momentum(world.model, state.velocities)
    world.step(state)
    count = world.contacts.counts[0]
    records = world.contacts.ints[0, :count]
    assert count >= 1 and (records[:, contacts.C_POINT_B] >= 0).all()  # edge points only
    x = state.positions[0]
    for a, b in ((square, triangle), (triangle, square)):
        for k in range(len(a)):
            middle = 0.5 * (x[a[k]] + x[a[(k + 1) % len(a)]])
            assert not contacts.point_in_polygon(middle[0], middle[1], x[b].copy(), len(b))
    # Pushed apart along x alone, and stopped (e = 0): the square's right edge and the
    # triangle's left edge move on together.
    np.testing.assert_allclose(H.momentum(world.model, state.velocities), momentum, atol=1e-12)
    v = state.velocities[0]
    assert v[square[1:3], 0].mean() == pytest.approx(v[triangle[[0, 2]], 0].mean(), abs=1e-9)
    np.testing.assert_allclose(v[:, 1], 0.0, atol=1e-12)


def test_a_static_corner_an_edge_sweeps_over_next_to_its_end_holds_the_edge():
    """A sheared box (its bottom edge falling 0.1 rad to the right, its right edge
    leaning 0.1 rad left: a soft box tipping off a pad's end in the `boxes` scene),
    moving down and left, whose lowest corner passes just right of the pad's top corner
    and enters the pad through its side, which pushes it back out: after the substep
    the pad's corner lies outside the box (right of its side edge) and no box corner is
    inside the pad, yet the box's bottom edge has swept over the pad's corner and runs
    15 mm deep through the pad. The corner crossed that edge (`crossed_moving_edge`),
    so it holds the edge up."""
    tilt, corner = 0.1, np.array([1.005, 0.105])
    along, up = np.array([np.cos(tilt), -np.sin(tilt)]), np.array([-np.sin(tilt), np.cos(tilt)])
    box = [corner - 0.6 * along, corner, corner + 0.4 * up, corner - 0.6 * along + 0.4 * up]
    spec = H.scene(
        [H.polygon("box", box, mass=1.0, velocity=[-1.0, -2.0], restitution=0.0)],
        statics=[{"name": "pad", "box": {"center": [0.5, 0.05], "size": [1.0, 0.1]}}],
        effects=["static_contacts"],
        dt=0.01,
        substeps=1,
    )
    world = H.build(spec)
    state = world.initial_state()
    world.step(state)
    x = state.positions[0, H.outline_of(world, "box")]
    left, right = x[0], x[1]
    assert right[0] > 1.0  # out of the pad's side
    normal = np.array([right[1] - left[1], left[0] - right[0]]) / np.linalg.norm(right - left)
    # The pad's corner is in front of the bottom edge (outside the box), as the contact
    # stage leaves a point: CONTACT_SKIN out. (Before: 15 mm behind it.)
    assert np.dot(np.array([1.0, 0.1]) - left, normal) == pytest.approx(CONTACT_SKIN, abs=1e-9)


@pytest.mark.parametrize("t", TS)
def test_resolve_contact_slow_approach_does_not_bounce(t):
    rng = np.random.default_rng(14)
    model = H.point_model([1.0, 2.0, 0.5], restitution_threshold=2.5)  # above the 2 m/s
    x, v, normal = _contact_setup(t, None, angle=0.7, depth=0.003, rng=rng)
    contacts.resolve_contact(
        x, v, v.copy(), model, 0, -1, 0.0, 1, 2, t, normal[0], normal[1], 0.003, 0.8
    )
    assert np.dot(_relative(v, t), normal) == pytest.approx(0.0, abs=1e-12)


def test_resolve_contact_separating_point_gets_no_impulse_but_is_pushed_out():
    rng = np.random.default_rng(15)
    model = H.point_model([1.0, 1.0, 1.0])
    x, v, normal = _contact_setup(0.4, None, angle=0.2, depth=0.02, rng=rng)
    v[0] += 5.0 * normal  # now leaving at 3 m/s
    v_before = v.copy()
    impulse, _ = contacts.resolve_contact(
        x, v, v.copy(), model, 0, -1, 0.0, 1, 2, 0.4, normal[0], normal[1], 0.02, 1.0
    )
    assert impulse == 0.0
    np.testing.assert_array_equal(v, v_before)
    assert np.dot(_relative(x, 0.4), normal) == pytest.approx(CONTACT_SKIN, abs=1e-12)


@pytest.mark.parametrize("restitution", [0.0, 0.5, 1.0])
def test_resolve_contact_against_a_static_edge(restitution):
    model = H.point_model([0.3], restitution_threshold=0.1)
    normal = np.array([0.6, 0.8])
    x = np.array([[1.0, 2.0]])
    v = np.array([[-3.0 * 0.6 + 0.8, -3.0 * 0.8 - 0.6]])  # approaching at 3 m/s, sliding 1
    x1, v1 = x.copy(), v.copy()
    impulse, weight = contacts.resolve_contact(
        x1, v1, v1.copy(), model, 0, -1, 0.0, -1, -1, 0.3, normal[0], normal[1], 0.05, restitution
    )
    assert weight == pytest.approx(1 / 0.3)
    np.testing.assert_allclose(x1[0], x[0] + (0.05 + CONTACT_SKIN) * normal, atol=1e-14)
    assert np.dot(v1[0], normal) == pytest.approx(3.0 * restitution, abs=1e-12)
    assert np.dot(v1[0], [-0.8, 0.6]) == pytest.approx(np.dot(v[0], [-0.8, 0.6]), abs=1e-12)
    assert impulse == pytest.approx(0.3 * 3.0 * (1 + restitution))


def test_resolve_contact_with_pinned_edge_and_pinned_point():
    rng = np.random.default_rng(16)
    model = H.point_model([1.0, 2.0, 2.0], pinned=[1, 2])
    x, v, normal = _contact_setup(0.3, None, angle=1.1, depth=0.01, rng=rng)
    v[1:] = 0.0
    vn = np.dot(v[0], normal)
    assert vn < -0.5
    x1, v1 = x.copy(), v.copy()
    contacts.resolve_contact(
        x1, v1, v1.copy(), model, 0, -1, 0.0, 1, 2, 0.3, normal[0], normal[1], 0.01, 0.5
    )
    np.testing.assert_array_equal(x1[1:], x[1:])
    np.testing.assert_array_equal(v1[1:], v[1:])
    np.testing.assert_allclose(x1[0], x[0] + (0.01 + CONTACT_SKIN) * normal, atol=1e-14)
    assert np.dot(v1[0], normal) == pytest.approx(-0.5 * vn, abs=1e-12)

    everything_pinned = H.point_model([1.0, 2.0, 2.0], pinned=[0, 1, 2])
    x2, v2 = x.copy(), v.copy()
    impulse, weight = contacts.resolve_contact(
        x2, v2, v2.copy(), everything_pinned, 0, -1, 0.0, 1, 2, 0.3, normal[0], normal[1], 0.01, 0.5
    )
    assert (impulse, weight) == (0.0, 0.0)
    np.testing.assert_array_equal(x2, x)
    np.testing.assert_array_equal(v2, v)


# --- the same, through the contact stage of a world ---------------------------------------


def _corner_on_edge_world(t: float, restitution: float, threshold: float = 0.0):
    """A light triangle falling apex-first onto the top edge of a rectangle, hitting it at
    parameter t along that edge (which runs from the top-right to the top-left corner).
    Only the body-contact stage runs: no springs, no gravity, one substep per step."""
    # The first step moves the apex by +0.4 dt and the slab by -0.1 dt along x.
    x_hit = 0.5 - t * 1.0 - 0.5 * 0.005
    apex_height = 0.001
    triangle = [(x_hit, apex_height), (x_hit + 0.05, 0.1), (x_hit - 0.05, 0.1)]
    spec = H.scene(
        [
            H.polygon("corner", triangle, mass=0.3, velocity=[0.4, -1.0], restitution=restitution),
            H.rectangle(
                "slab", (0.0, -0.1), (1.0, 0.2), mass=0.4, velocity=[-0.1, 0.2], restitution=0.0
            ),
        ],
        effects=["body_contacts"],
        restitution_threshold=threshold,
        dt=0.005,
        substeps=1,
    )
    return H.build(spec)


@pytest.mark.parametrize("t", [0.1, 0.5, 0.9])
@pytest.mark.parametrize("restitution", [0.3, 1.0])
def test_restitution_does_not_depend_on_where_the_edge_is_hit(t, restitution):
    # Equal point masses, where the demo's t-blind effective mass gave e = 0.3 at an edge
    # end but about 0.08 mid-edge. Here e holds everywhere, and momentum is conserved.
    world = _corner_on_edge_world(t, restitution)
    state = world.initial_state()
    model = world.model
    v0 = state.velocities[0].copy()
    world.step(state)
    assert world.contacts.counts[0] == 1
    p, q, i, j = world.contacts.ints[0, 0]
    assert q == -1  # a vertex
    got_t, nx, ny = world.contacts.floats[0, 0, : contacts.C_NY + 1]
    assert (p, i, j) == (H.outline_of(world, "corner")[0], *H.outline_of(world, "slab")[2:4])
    assert got_t == pytest.approx(t, abs=1e-9)
    np.testing.assert_allclose([nx, ny], [0.0, 1.0], atol=1e-12)

    def normal_speed(v):
        return (v[p] - (1 - got_t) * v[i] - got_t * v[j]) @ [nx, ny]

    v1 = state.velocities[0]
    assert normal_speed(v0) == pytest.approx(-1.2)
    assert normal_speed(v1) == pytest.approx(-restitution * normal_speed(v0), abs=1e-12)
    x1 = state.positions[0]
    gap = (x1[p] - (1 - got_t) * x1[i] - got_t * x1[j]) @ [nx, ny]
    assert gap == pytest.approx(CONTACT_SKIN, abs=1e-12)
    np.testing.assert_allclose(H.momentum(model, state.velocities)[0], model.point_masses @ v0)
    if restitution == 1.0:
        ke0 = 0.5 * model.point_masses @ (v0**2).sum(axis=1)
        assert H.kinetic_energy(model, state.velocities)[0] == pytest.approx(ke0, rel=1e-12)


def test_elements_are_the_triangles_the_springs_close():
    box = builders.rectangle(np.zeros(2), np.array([1.0, 0.5]))
    corners = builders.element_triangles(box)
    assert sorted(map(sorted, corners.tolist())) == [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]
    assert all(builders.signed_area(box.points[t]) == pytest.approx(0.25) for t in corners)
    # A ring blob keeps the triangles with its hub (point n): (hub, i, i+1), (hub, i, i+2).
    ring = builders.ring_blob(np.zeros(2), 1.0, 12)
    spokes = builders.element_triangles(ring)
    assert len(spokes) == 24 and (spokes == 12).any(axis=1).all()
    assert all(builders.signed_area(ring.points[t]) > 0 for t in spokes)
    assert builders.element_triangles(builders.pressure_ring(np.zeros(2), 1.0, 12)).size == 0


def test_an_element_floor_unfolds_a_corner_the_outline_floor_does_not_see():
    # A 1 m box with nothing but the area floor, its corner 2 pushed across the diagonal
    # (1, 3): a dart whose outline keeps a quarter of its area (above the 0.1 floor) while
    # the element (1, 2, 3) is inside out.
    spec = H.scene([H.rectangle("box", (0.5, 0.5), (1.0, 1.0), area_floor=0.1)])
    world = H.build({**spec, "effects": ["area_floor"]})
    state = world.initial_state()
    state.positions[0, 2] = [0.2, 0.3]
    m = world.model

    def areas(x: np.ndarray) -> np.ndarray:
        return np.array([builders.signed_area(x[t]) for t in m.element_points])

    assert builders.signed_area(state.positions[0, m.outline_points]) == pytest.approx(0.25)
    assert areas(state.positions[0]).min() == pytest.approx(-0.25)
    centre = state.positions[0].mean(axis=0)
    world.step(state)
    x = state.positions[0]
    assert (areas(x) >= m.element_area_floors - 1e-12).all()
    np.testing.assert_allclose(x.mean(axis=0), centre, atol=1e-12)  # no net push
    np.testing.assert_allclose(state.velocities[0], 0.0, atol=1e-12)  # nothing was moving
