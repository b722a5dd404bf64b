"""The facet normals from minors against the wedge products, and batched pair geometries."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from forceplan.planner.model.wrench import WrenchBox
from forceplan.planner.stability.zonotope import (
    facet_normals,
    facet_normals_wedge,
    pair_facets,
    pair_geometries,
    pair_geometry,
)


def unit(N):
    n = np.linalg.norm(N, axis=-1, keepdims=True)
    return N / np.where(n > 0, n, 1.0), n[..., 0]


@pytest.mark.parametrize("seed", range(3))
def test_minor_normals_equal_the_wedge_normals_up_to_sign_and_scale(seed):
    rng = np.random.default_rng(seed)
    G = rng.normal(size=(20, 6, 12))
    G[:4, :, 8] = 2.0 * G[:4, :, 1]  # dependent generators: their subsets span no facet
    a, na = unit(facet_normals(G))
    b, nb = unit(facet_normals_wedge(G))
    facet = nb > 1e-9 * nb.max(axis=1, keepdims=True)
    assert np.allclose(np.abs((a * b).sum(-1))[facet], 1.0, atol=1e-9)
    # where the wedge gives no facet, the minors give none either (relative to the largest)
    assert (na[~facet] <= 1e-9 * na.max(axis=1, keepdims=True).repeat(792, 1)[~facet]).all()
    # orthogonal to the generators of their subset
    from forceplan.planner.stability.zonotope import _SUBSETS5

    dots = np.einsum("bsj,bjsk->bsk", a, G[:, :, _SUBSETS5])
    assert np.abs(dots).max() < 1e-9


def test_an_ill_conditioned_first_block_falls_back_to_the_wedge():
    rng = np.random.default_rng(5)
    G = rng.normal(size=(2, 6, 12))
    G[0, :, 5] = G[0, :, 4]  # first six generators singular
    a, _ = unit(facet_normals(G))
    b, nb = unit(facet_normals_wedge(G))
    facet = nb > 1e-9
    assert np.allclose(np.abs((a * b).sum(-1))[facet], 1.0, atol=1e-9)


def test_batched_geometries_and_facets_equal_the_single_ones():
    rng = np.random.default_rng(1)
    box = WrenchBox((13.0, 40.0, 13.0, 0.3, 0.05, 0.1), 100.0)  # the paper's box
    Ts = [pin.SE3(pin.exp3(rng.normal(size=3)), 0.3 * rng.normal(size=3)) for _ in range(10)]
    gl, gr = Ts[:5], Ts[5:]
    many = pair_geometries(
        np.array([t.homogeneous for t in gl]), np.array([t.homogeneous for t in gr]), box
    )
    for a, b, g in zip(gl, gr, many, strict=True):
        one = pair_geometry(a, b, box)
        for f in ("W", "f0", "K", "line_dir", "G", "Wc"):
            assert np.allclose(getattr(one, f), getattr(g, f), atol=1e-12)
        assert one.line_limit == pytest.approx(g.line_limit)
    fa = pair_facets(many, chunk=2)
    fb = pair_facets(many)
    for x, y in zip(fa, fb, strict=True):
        assert np.array_equal(x.normals, y.normals) and np.array_equal(x.halfwidth, y.halfwidth)
