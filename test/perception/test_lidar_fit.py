"""The lidar fit's compiled tile fits against the textbook linear algebra they stand for.

Each tile's line is the principal axis of its scatter matrix; its circle is Kåsa's linear
least-squares solution followed by Gauss–Newton steps with the radius eliminated (Jacobian
ū − u_i, solved with numpy's 2×2 solver here); residuals are those of the final centre.
"""

import math

import numpy as np

from hybrid_nav_ros.perception import lidar_fit as tile_fit
from hybrid_nav_ros.perception.lidar_fit import fit_tiles


def _reference(run: np.ndarray, r_max: float, iterations: int) -> dict:
    """The figures of one tile, computed with numpy's linear algebra."""
    xy = np.column_stack((run.real, run.imag))
    mean = xy.mean(axis=0)
    w = xy - mean
    scatter = w.T @ w
    values, vectors = np.linalg.eigh(scatter)
    direction = vectors[:, 1]
    normal = vectors[:, 0]
    square = (w * w).sum(axis=1)
    z = np.linalg.solve(scatter, 0.5 * w.T @ square)
    centre = mean + z
    for _ in range(iterations):
        offset = xy - centre
        dist = np.hypot(offset[:, 0], offset[:, 1])
        unit = offset / dist[:, None]
        jacobian = unit.mean(axis=0) - unit
        residual = dist - dist.mean()
        centre = centre - np.linalg.solve(jacobian.T @ jacobian, jacobian.T @ residual)
    dist = np.hypot(*(xy - centre).T)
    radius = dist.mean()
    return {'mean': complex(*mean), 'direction': complex(*direction),
            'centre': complex(*centre), 'radius': radius,
            'line_rms': math.sqrt(max(values[0], 0.0) / len(run)),
            'line_misfit': np.abs(w @ normal).max(),
            'circle_misfit': np.abs(dist - radius).max(),
            'circle_rms': math.sqrt(np.mean((dist - radius) ** 2)),
            'good': radius <= r_max and float((centre - mean) @ mean) > 0.0}


def _arcs(rng: np.random.Generator, count: int) -> list[np.ndarray]:
    """Noisy partial arcs of legs to pillars, 4-60 returns, seen from the origin."""
    tiles = []
    for _ in range(count):
        n, radius = int(rng.integers(4, 61)), rng.uniform(0.05, 1.0)
        centre = rng.uniform(1.0, 3.0) * np.exp(1j * rng.uniform(-math.pi, math.pi))
        angles = np.angle(-centre) + rng.uniform(0.2, 1.2) * np.linspace(-1, 1, n)
        tiles.append(centre + radius * np.exp(1j * angles)
                     + rng.normal(0, rng.choice([0.003, 0.01]), n))
    return tiles


def _tiling(tiles: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The returns of the tiles one after the other, each tile's start and size."""
    sizes = np.array([len(t) for t in tiles])
    return np.concatenate(tiles), np.concatenate(([0], np.cumsum(sizes)[:-1])), sizes


def test_compiled_fits_equal_the_linear_algebra_of_every_tile():
    tiles = _arcs(np.random.default_rng(5), 200)
    points, starts, sizes = _tiling(tiles)
    shapes, figures = fit_tiles(points, starts, sizes, 1.5, 2, 0.0)
    for k, run in enumerate(tiles):
        ref = _reference(run, 1.5, 2)
        assert abs(shapes[k, tile_fit.MEAN] - ref['mean']) < 1e-12
        # a line direction is defined up to its sign
        assert abs((shapes[k, tile_fit.DIRECTION] * ref['direction'].conjugate()).imag) < 1e-9
        assert abs(shapes[k, tile_fit.CENTRE] - ref['centre']) < 1e-7
        for column, name in ((tile_fit.RADIUS, 'radius'), (tile_fit.LINE_RMS, 'line_rms'),
                             (tile_fit.LINE_MISFIT, 'line_misfit'),
                             (tile_fit.CIRCLE_MISFIT, 'circle_misfit'),
                             (tile_fit.CIRCLE_RMS, 'circle_rms')):
            assert abs(figures[k, column] - ref[name]) < 1e-7, name
        assert (figures[k, tile_fit.GOOD] > 0.0) == ref['good']


def test_collinear_returns_have_a_line_and_no_algebraic_circle():
    run = np.linspace(1.0 + 1.0j, 2.0 - 0.5j, 12)
    shapes, figures = fit_tiles(run, np.array([0]), np.array([12]), 1.5, 0, 1e-9)
    assert figures[0, tile_fit.LINE_MISFIT] < 1e-12 and figures[0, tile_fit.LINE_RMS] < 1e-7
    assert shapes[0, tile_fit.CENTRE] == 2.0 * shapes[0, tile_fit.MEAN]    # start behind them
    assert abs(abs((run[-1] - run[0]) / abs(run[-1] - run[0]))
               - abs(shapes[0, tile_fit.DIRECTION])) < 1e-12


def test_a_tiles_fit_depends_on_its_own_returns_only():
    # the merges fit only the joined pairs (perception.lidar_fit._merge_circles) and keep the
    # other tiles' fits: a tile's figures must not depend on the tiles fitted beside it, for
    # disjoint subsets and for overlapping pairs (merge candidates)
    rng = np.random.default_rng(11)
    points, starts, sizes = _tiling(_arcs(rng, 40))

    def fit(chosen_starts, chosen_sizes):
        shapes, figures = fit_tiles(points, np.asarray(chosen_starts), np.asarray(chosen_sizes),
                                    1.5, 1, 1e-9)
        return [tuple(shapes[k]) + tuple(figures[k]) for k in range(len(chosen_starts))]

    every = fit(starts, sizes)
    for _ in range(20):
        chosen = np.sort(rng.choice(len(sizes), int(rng.integers(1, 6)), replace=False))
        assert fit(starts[chosen], sizes[chosen]) == [every[k] for k in chosen]
        pairs = chosen[chosen + 1 < len(sizes)]
        if len(pairs):
            joined = fit(starts[pairs], sizes[pairs] + sizes[pairs + 1])
            assert joined == [fit([starts[k]], [sizes[k] + sizes[k + 1]])[0] for k in pairs]


def test_packed_settings_unpack_to_the_same_fields():
    settings = tile_fit.FitSettings(0.02, 1.5, 0.05, 0.04, 0.3, 3, 0.1, 5, 1, 1e-9, 0.23, 0.15,
                                    2)
    assert tile_fit.unpacked_settings(tile_fit.packed_settings(settings)) == settings
