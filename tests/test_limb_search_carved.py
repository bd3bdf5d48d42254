"""The limb search's preparation in C++ (``_core.near_grid``, ``_core.limb_pool``) against the
numpy code it replaced (tests/limb_search_reference.py), on carved studio frames: the same
evidence, the same voxels, the same scores and search results."""

import numpy as np
import pytest

import voxmocap
import voxmocap.synth as synth
from limb_search_reference import limb_pool, near_grid, search_or_score
from voxmocap import BodyModel
from voxmocap.limb_search import (
    _POOL,
    LIMB_ANGLES,
    LimbSearchParams,
    VoxelEvidence,
    _inputs,
    limb_score,
    search_limb,
)


@pytest.fixture(scope="module")
def carved():
    # A walk and a jumping jack (arms overhead beside the head, against the torso, legs
    # apart): carved by 6 cameras, so the hull's excess is in the voxels.
    cams = synth.default_rig(6)
    renderer = synth.Renderer(cams)
    carver = voxmocap.Carver(cams, 25.0, ((-2500, -2500, 0), (2500, 2500, 2300)))
    out = []
    for motion, subject, frames in (
        ("walk", "adult_female", (1, 4)),
        ("jumping_jack", "adult_male", (2, 5)),
    ):
        sm = synth.SubjectModel(subject)
        mo = synth.make_motion(motion, sm, fps=10.0, frames=max(frames) + 1, seed=1)
        model = BodyModel(sm.dimensions)
        for f in frames:
            vox = carver.carve(renderer.masks(sm.primitives(mo, f)))
            out.append((VoxelEvidence.of(vox), model, mo.states[f]))
    return out


def _states(model, truth, rng):
    """The true state and limbs swung off it (through the torso, out into empty space)."""
    yield truth
    for _ in range(3):
        x = truth.copy()
        x[7:] = np.clip(x[7:] + rng.normal(0.0, 0.6, len(x) - 7), model.lower, model.upper)
        yield x


def test_the_evidence_is_the_numpy_dilation(carved):
    for evidence, _, _ in carved:
        idx = np.round((evidence.centers - evidence.origin) / evidence.voxel_size).astype(int)
        near, lo = near_grid(idx)
        np.testing.assert_array_equal(evidence.lo, lo)
        assert evidence.near.dtype == np.uint8 and evidence.near.shape == near.shape
        np.testing.assert_array_equal(evidence.near, near)


def test_pools_scores_and_searches_as_before(carved):
    rng = np.random.default_rng(0)
    params = LimbSearchParams()
    n_pool = n_moved = 0
    for evidence, model, truth in carved:
        for x in _states(model, truth, rng):
            for limb in LIMB_ANGLES:
                ref = limb_pool(evidence, model, x, limb, params)
                found_ref, score_ref, start_ref = search_or_score(
                    evidence, model, x, limb, params, search=False
                )
                assert limb_score(evidence, model, x, limb) == score_ref
                assert start_ref == score_ref
                n_pool += len(ref)
            limb = "arm_l" if n_moved % 2 == 0 else "leg_r"
            found_ref, score_ref, start_ref = search_or_score(
                evidence, model, x, limb, params, search=True
            )
            found, score, start = search_limb(evidence, model, x, limb)
            np.testing.assert_array_equal(found, found_ref)
            assert (score, start) == (score_ref, start_ref)
            n_moved += not np.array_equal(found, x)
    assert n_pool > 5000  # the frames gave the pools something to hold
    assert n_moved >= 2  # and some searches moved a limb


def test_the_pool_is_the_numpy_pool(carved):
    rng = np.random.default_rng(1)
    params = LimbSearchParams()
    for evidence, model, truth in carved:
        for x in _states(model, truth, rng):
            for limb in LIMB_ANGLES:
                ref = limb_pool(evidence, model, x, limb, params)
                got = _inputs(evidence, model, x, limb, params)[_POOL]
                np.testing.assert_array_equal(got, ref)
