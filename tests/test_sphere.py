import numpy as np
import pytest

from milpgrasp import covering_angle, fibonacci_directions, random_directions, sphere_directions
from milpgrasp.sphere import as_directions, printed_covering_angle


@pytest.mark.parametrize("n, dim", [(1, 2), (3, 2), (1, 3), (4, 3), (2, 4), (3, 6), (4, 6)])
def test_grid_count_unit_distinct(n, dim):
    d = sphere_directions(n, dim)
    assert d.shape == (2 * dim * n ** (dim - 1), dim)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-14)
    assert np.unique(np.round(d, 12), axis=0).shape[0] == d.shape[0]


def test_grid_is_cell_centred_on_the_cube_faces():
    d = sphere_directions(4, 3)
    cube = d / np.max(np.abs(d), axis=1, keepdims=True)
    off = np.sort(np.abs(cube), axis=1)[:, :2]  # the two off-face coordinates
    np.testing.assert_allclose(np.sort(np.unique(np.round(off, 12))), [0.25, 0.75])
    # each face holds n^(dim-1) = 16 directions, faces ordered +e0, -e0, +e1, ...
    faces = np.argmax(np.abs(cube), axis=1) * 2 + (cube[np.arange(len(cube)), np.argmax(np.abs(cube), axis=1)] < 0)
    assert faces.tolist() == np.repeat(np.arange(6), 16).tolist()


def test_grid_deterministic_and_fresh_copies():
    a = sphere_directions(3, 6)
    b = sphere_directions(3, 6)
    np.testing.assert_array_equal(a, b)
    a[0] = 0.0  # a copy: the cache is not corrupted
    assert np.linalg.norm(sphere_directions(3, 6)[0]) == pytest.approx(1.0)


def test_n1_is_the_coordinate_directions():
    np.testing.assert_array_equal(sphere_directions(1, 3), np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1.0]]))


def _max_gap_angle(dirs, probes):
    cos = np.clip((probes @ dirs.T).max(axis=1), -1.0, 1.0)
    return float(np.arccos(cos).max())


@pytest.mark.parametrize("n, dim", [(4, 3), (2, 3), (3, 2), (2, 4), (1, 6)])
def test_covering_angle_bounds_a_dense_random_search(n, dim):
    dirs = sphere_directions(n, dim)
    probes = random_directions(60_000, dim, rng=7)
    # refine the worst probes by a local random search
    worst = probes[np.argsort((probes @ dirs.T).max(axis=1))[:50]]
    rng = np.random.default_rng(3)
    for scale in (0.05, 0.01, 0.002):
        cand = worst[:, None, :] + scale * rng.normal(size=(worst.shape[0], 40, dim))
        cand = cand.reshape(-1, dim)
        cand /= np.linalg.norm(cand, axis=1, keepdims=True)
        worst = np.vstack([worst, cand])
        worst = worst[np.argsort((worst @ dirs.T).max(axis=1))[:50]]
    found = _max_gap_angle(dirs, np.vstack([probes, worst]))
    assert found <= covering_angle(n, dim)
    if n == 1:  # the worst direction is a cube diagonal, acos(1/sqrt(dim)) from every +-e_k
        assert found == pytest.approx(np.arccos(1 / np.sqrt(dim)), abs=0.02)
    else:  # the bound is not loose: a face centre or a cell corner is nearly as bad
        assert covering_angle(n, dim) <= 1.25 * found


def test_printed_proposition_2_is_too_small():
    # errata 2: p = 3, n = 4: the printed sqrt(p)/(2n) = 0.217 but vectors at 0.339 rad exist
    dirs = sphere_directions(4, 3)
    assert printed_covering_angle(4, 3) == pytest.approx(np.sqrt(3) / 8)
    found = _max_gap_angle(dirs, random_directions(100_000, 3, rng=1))
    assert found > 0.33
    assert printed_covering_angle(4, 3) < found <= covering_angle(4, 3)
    # the face centre e_z is atan(sqrt(2)/4) from its nearest sample
    face_centre = _max_gap_angle(dirs, np.array([[0.0, 0.0, 1.0]]))
    assert face_centre == pytest.approx(np.arctan(np.sqrt(2) / 4))
    assert face_centre > printed_covering_angle(4, 3)


def test_covering_angle_formula():
    assert covering_angle(4, 3) == pytest.approx(2 * np.arctan(np.sqrt(2) / 8))
    assert covering_angle(4, 6) == pytest.approx(2 * np.arctan(np.sqrt(5) / 8))
    assert covering_angle(8, 3) < covering_angle(4, 3)


def test_random_directions_unit_and_seeded():
    a = random_directions(500, 4, rng=5)
    np.testing.assert_allclose(np.linalg.norm(a, axis=1), 1.0)
    np.testing.assert_array_equal(a, random_directions(500, 4, rng=5))
    assert not np.allclose(a, random_directions(500, 4, rng=6))
    assert abs(a.mean(axis=0)).max() < 0.1
    np.testing.assert_array_equal(random_directions(3, 3, rng=np.random.default_rng(2)), random_directions(3, 3, rng=2))


def test_fibonacci_directions_even_spread():
    d = fibonacci_directions(400)
    assert d.shape == (400, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    gram = d @ d.T
    np.fill_diagonal(gram, -1.0)
    nearest = np.arccos(np.clip(gram.max(axis=1), -1, 1))
    # an even spread of 400 points: nearest-neighbour angles within a factor 2 of each other
    assert nearest.max() < 2.0 * nearest.min()
    probes = random_directions(20_000, 3, rng=0)
    fib_gap = _max_gap_angle(d, probes)
    assert fib_gap < 0.15  # a cap of area 4 pi / 400 has radius 0.1
    assert fib_gap < 0.7 * _max_gap_angle(random_directions(400, 3, rng=1), probes)


def test_as_directions():
    np.testing.assert_array_equal(as_directions(2, 3), sphere_directions(2, 3))
    d = as_directions([[3.0, 4.0], [0.0, -2.0]], 2)
    np.testing.assert_allclose(d, [[0.6, 0.8], [0.0, -1.0]])


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: sphere_directions(0, 3), r"`n` must be >= 1"),
        (lambda: sphere_directions(3, 1), r"`dim` must be >= 2"),
        (lambda: covering_angle(0, 3), r"`n` must be >= 1"),
        (lambda: covering_angle(2, 1), r"`dim` must be >= 2"),
        (lambda: random_directions(0, 3), r"`m` must be >= 1"),
        (lambda: random_directions(5, 1), r"`dim` must be >= 2"),
        (lambda: random_directions(5, 3, rng=-1), r"`rng` must be a non-negative seed"),
        (lambda: fibonacci_directions(0), r"`m` must be >= 1"),
        (lambda: sphere_directions(40, 6), r"`n`=40 in `dim`=6 would give"),
        (lambda: as_directions(0, 3), r"`directions` as a grid resolution must be >= 1"),
        (lambda: as_directions([[1.0, 0.0]], 3), r"`directions` must have shape \(\*, 3\)"),
        (lambda: as_directions([[1.0, np.nan, 0.0]], 3), r"`directions` must contain only finite values"),
        (lambda: as_directions([[0.0, 0.0, 0.0]], 3), r"`directions` must not contain zero rows"),
        (lambda: as_directions(np.zeros((0, 3)), 3), r"`directions` must hold at least one direction"),
    ],
)
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


@pytest.mark.parametrize("value", [2.5, True, "3"])
def test_directions_of_the_wrong_kind(value):
    with pytest.raises(TypeError, match=r"`directions` must be a grid resolution"):
        as_directions(value, 3)


def test_non_integer_resolution():
    with pytest.raises(TypeError, match=r"`n` must be an integer"):
        sphere_directions(2.0, 3)
