"""Whole-particle partition (fem_app.mesh.partition): balanced, compact, whole bodies."""

import numpy as np
import pytest

from fem_app.mesh.partition import bisect_particles, cell_parts


def grid(n, shape=(1.0, 1.0, 2.0), seed=0):
    rng = np.random.default_rng(seed)
    return rng.random((n, 3)) * np.asarray(shape)


@pytest.mark.parametrize("nparts", [1, 2, 3, 4, 7])
def test_parts_are_balanced_to_one_particle(nparts):
    c = grid(500)
    w = np.random.default_rng(1).integers(200, 400, 500).astype(float)
    part = bisect_particles(c, w, nparts)
    assert set(part.tolist()) == set(range(nparts))
    load = np.bincount(part, weights=w, minlength=nparts)
    levels = int(np.ceil(np.log2(nparts))) if nparts > 1 else 0
    assert np.abs(load - w.sum() / nparts).max() <= levels * w.max() + 1e-9


def test_two_parts_cut_the_longest_axis_by_a_plane():
    c = grid(400)  # box 1 x 1 x 2: the cut is normal to z
    part = bisect_particles(c, np.ones(400), 2)
    assert np.bincount(part).tolist() == [200, 200]
    assert c[part == 0, 2].max() <= c[part == 1, 2].min()
    four = bisect_particles(c, np.ones(400), 4)
    for k in range(4):  # four compact parts: each is one quadrant of the two cuts
        box = c[four == k]
        others = c[four != k]
        lo, hi = box.min(axis=0), box.max(axis=0)
        assert not np.any(np.all((others > lo) & (others < hi), axis=1))


def test_partition_is_deterministic_and_independent_of_ties():
    c = np.repeat(np.arange(5.0)[:, None], 3, axis=1).repeat(4, axis=0)  # 4 particles at each point
    a = bisect_particles(c, np.ones(len(c)), 2)
    b = bisect_particles(c, np.ones(len(c)), 2)
    assert np.array_equal(a, b) and np.bincount(a).tolist() == [10, 10]


def test_cells_of_one_body_share_a_part():
    rng = np.random.default_rng(3)
    body = rng.integers(1, 40, 5000)
    centre = grid(40)[body - 1]
    cen = centre + 1e-3 * rng.standard_normal((5000, 3))
    parts = cell_parts(body, cen, 3)
    for b in np.unique(body):
        assert len(np.unique(parts[body == b])) == 1
    counts = np.bincount(parts)
    assert counts.max() - counts.min() <= 2 * np.bincount(body).max()


def test_bad_number_of_parts():
    with pytest.raises(ValueError, match="nparts"):
        bisect_particles(grid(3), np.ones(3), 0)


class _Comm:
    def __init__(self, size):
        self.size = size


def test_which_loads_use_the_particle_partition():
    from fem_app.errors import InputFileError
    from fem_app.mesh.io import PARTICLES_PER_RANK_AUTO, whole_particle_partition

    assert not whole_particle_partition("particles", 100, _Comm(1))  # serial: nothing to partition
    assert not whole_particle_partition("graph", 100, _Comm(2))
    assert whole_particle_partition("auto", PARTICLES_PER_RANK_AUTO * 2, _Comm(2))
    assert not whole_particle_partition("auto", PARTICLES_PER_RANK_AUTO * 2 - 1, _Comm(2))
    assert whole_particle_partition("particles", 2, _Comm(2))
    with pytest.raises(InputFileError, match="a particle per rank"):
        whole_particle_partition("particles", 3, _Comm(4))
    with pytest.raises(ValueError, match="unknown"):
        whole_particle_partition("metis", 10, _Comm(2))
