"""When kept candidate lists still hold: the relative-motion bound of lists.py against brute force."""

import numpy as np
import pytest
from mpi4py import MPI

from fem_app.compress.contact.lists import KEEP, BodyGroups, body_spheres, relative_approach

SKIN, REACH = 0.1, 0.3


def _bed(rng, bodies=18, cells=6):
    """(cells (n, 4, 3), body (n,)): small clusters of cell nodes on a jittered 3 x 3 x 2 grid, spacing 0.55."""
    g = np.stack(np.meshgrid(np.arange(3), np.arange(3), np.arange(2), indexing="ij"), -1).reshape(-1, 3)[:bodies]
    centres = 0.55 * g + 0.02 * rng.standard_normal((bodies, 3))
    body = np.repeat(np.arange(bodies), cells)
    x = centres[body][:, None, :] + 0.2 * rng.uniform(-1, 1, (len(body), 4, 3))
    return x, body


def _approach(x0, x, body, comm=MPI.COMM_SELF):
    groups = BodyGroups.of(body, comm)
    return relative_approach(groups, body_spheres(groups, x0, comm), x - x0, REACH, SKIN, comm)


def _node_pairs(x0, x, body):
    """(distance at x0, distance at x) of every pair of nodes of different bodies."""
    a0, a = x0.reshape(-1, 3), x.reshape(-1, 3)
    nb = np.repeat(body, 4)
    i, j = np.triu_indices(len(a0), 1)
    other = nb[i] != nb[j]
    i, j = i[other], j[other]
    return np.linalg.norm(a0[i] - a0[j], axis=1), np.linalg.norm(a[i] - a[j], axis=1)


def test_a_common_translation_is_no_approach():
    """The whole bed moved by 100 skins: the lists hold and nothing approached anything."""
    x0, body = _bed(np.random.default_rng(1))
    holds, approach = _approach(x0, x0 + np.array([3.0, -7.0, -10.0]), body)
    assert holds and approach < 1e-12


@pytest.mark.parametrize("seed", range(6))
def test_the_bound_holds_for_random_motions(seed):
    """A large common drift, per-body translations and rotations, node jitter: whenever the lists are said
    to hold, no two nodes of different bodies that were beyond the reach R came within R - 0.9 s, and the
    returned approach bounds how much closer any pair within R came."""
    rng = np.random.default_rng(seed)
    x0, body = _bed(rng)
    nb = body.max() + 1
    angle = 0.02 * rng.standard_normal(nb)  # about z, through each body's centre
    c = np.array([x0[body == b].reshape(-1, 3).mean(axis=0) for b in range(nb)])
    rel = x0 - c[body][:, None, :]
    cs, sn = np.cos(angle)[body][:, None], np.sin(angle)[body][:, None]
    rot = np.stack([cs * rel[..., 0] - sn * rel[..., 1], sn * rel[..., 0] + cs * rel[..., 1], rel[..., 2]], -1) - rel
    seen = set()
    for scale in (0.05, 0.2, 0.4, 1.0):
        x = (x0 + rng.uniform(-3, 3, 3) + scale * SKIN * rng.standard_normal((nb, 3))[body][:, None, :]
             + rot + 0.02 * SKIN * rng.standard_normal(x0.shape))
        holds, approach = _approach(x0, x, body)
        d0, d = _node_pairs(x0, x, body)
        near = d0 <= REACH
        assert np.all(d0[near] - d[near] <= approach + 1e-12)
        if holds:
            assert approach <= KEEP * SKIN
            assert np.all(d[~near] > REACH - KEEP * SKIN)
        seen.add(holds)
    assert seen == {True, False}  # both outcomes met


def test_neighbours_approaching_by_more_than_the_skin_break_the_lists():
    """Two neighbouring bodies pushed towards each other by 0.85 s hold, by 0.95 s do not (the bound does not
    know the direction: apart counts alike); a far body may move much more, as long as it stays beyond the
    reach."""
    x0, body = _bed(np.random.default_rng(2), bodies=3)  # bodies 0, 1, 2 along z (grid 0, 0, 0..1) then y
    toward = x0[body == 0].reshape(-1, 3).mean(axis=0) - x0[body == 1].reshape(-1, 3).mean(axis=0)
    toward /= np.linalg.norm(toward)
    for push, expect in ((0.85, True), (0.95, False)):
        x = x0.copy()
        x[body == 1] += push * SKIN * toward
        holds, approach = _approach(x0, x, body)
        assert holds is expect
        assert approach == pytest.approx(push * SKIN, rel=1e-9)
    # a fourth body 3 away moves 5 skins towards the others: it stays beyond the reach, the lists hold;
    # 25 skins (to within 0.3 of them) are too many
    far = x0[body == 2] + np.array([0.0, 3.0, 0.0])
    x0, body = np.concatenate([x0, far]), np.concatenate([body, np.full(len(far), 3)])
    for move, expect in ((5, True), (25, False)):
        x = x0.copy()
        x[body == 3, :, 1] -= move * SKIN
        assert _approach(x0, x, body)[0] is expect


@pytest.mark.mpi(min_size=2)
def test_relative_approach_under_mpi_equals_serial():
    """The cells of each body split over the ranks: the same decision and bound as on one rank."""
    comm = MPI.COMM_WORLD
    rng = np.random.default_rng(7)
    x0, body = _bed(rng)
    x = x0 + rng.uniform(-3, 3, 3) + 0.3 * SKIN * rng.standard_normal((body.max() + 1, 3))[body][:, None, :]
    mine = np.arange(len(body)) % comm.size == comm.rank
    par = _approach(x0[mine], x[mine], body[mine], comm)
    ser = _approach(x0, x, body)
    assert par[0] == ser[0] and par[1] == pytest.approx(ser[1], rel=1e-12)
