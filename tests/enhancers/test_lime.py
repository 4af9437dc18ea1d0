"""LIME: the assembled system's properties, the fast solver against the direct reference, the enhancer."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg  # noqa: F401  (sp.linalg)

from enhancers.lime import measure
from enhancers.lime.enhancer import LIME
from enhancers.lime import solver as S
from enhancers.lime.solver.assembly import _edge_arrays
from enhancers.lime.solver.bound import _bound_factors, _energy_bound
from enhancers.lime.solver.vectors import PARALLEL_MIN
from tests.conftest import shared_path
from toolkit.core.errors import ToolkitError
from toolkit.core.registry import create_enhancer

LIME_IMAGES = ["1", "2", "3", "4", "6", "7", "8", "9", "10"]
# long side of the downscaled copies: keeps the direct reference well under a second per image
TEST_SIDE = 200


def _downscaled(path, side=TEST_SIDE) -> np.ndarray:
    image = cv2.imread(str(path))
    assert image is not None, path
    f = side / max(image.shape[:2])
    return cv2.resize(image, None, fx=f, fy=f, interpolation=cv2.INTER_AREA) if f < 1 else image


def _t_hat(bgr):
    return bgr.max(axis=2).astype(np.float64) / 255.0


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def _night_crops():
    """Night crops of UAVDark135 person11: a full frame at quarter size, and two native-resolution
    patches (one on the lit street, one in the dark corner)."""
    folder = shared_path("data", "uavdark135_person11")
    frame = cv2.imread(str(folder / "00001.jpg"))
    return {"frame_480x270": cv2.resize(frame, (480, 270), interpolation=cv2.INTER_AREA),
            "patch_287_lit": frame[400:687, 800:1087],
            "patch_255_dark": frame[0:255, 0:255],
            "frame103_patch": cv2.imread(str(folder / "00103.jpg"))[500:700, 1200:1460]}


# -- the assembled system ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small_system():
    rng = np.random.default_rng(0)
    t_hat = cv2.GaussianBlur(rng.random((23, 31)), (0, 0), 2.0)
    a_h, a_v = S.smoothness_weights(t_hat)
    return t_hat, a_h, a_v


def test_matrix_is_symmetric_diagonally_dominant_with_unit_row_sums(small_system):
    t_hat, a_h, a_v = small_system
    a = S.assemble_matrix(a_h, a_v, 0.15)
    assert a.shape == (t_hat.size,) * 2
    assert abs(a - a.T).max() == 0
    dense = a.toarray()
    off = dense - np.diag(np.diag(dense))
    assert (off <= 0).all()
    # graph Laplacian plus the identity: each row sums to 1, so the dominance margin is exactly 1
    np.testing.assert_allclose(dense.sum(axis=1), 1.0, atol=1e-9 * np.abs(dense).max())
    assert (np.diag(dense) - np.abs(off).sum(axis=1) > 0.999).all()
    assert np.linalg.eigvalsh(dense).min() > 0.999


def test_loop_assembly_builds_the_same_matrix(small_system):
    _, a_h, a_v = small_system
    diff = S.assemble_matrix_loop(a_h, a_v, 0.15) - S.assemble_matrix(a_h, a_v, 0.15)
    assert abs(diff).max() <= 1e-9 * abs(S.assemble_matrix(a_h, a_v, 0.15)).max()


def test_matrix_matches_its_definition(small_system):
    """I + α Σ_d D_dᵀ diag(A_d) D_d with D_d built as explicit forward-difference matrices."""
    t_hat, a_h, a_v = small_system
    h, w = t_hat.shape
    d1 = lambda n: sp.diags([-np.ones(n - 1), np.ones(n - 1)], [0, 1], shape=(n - 1, n))
    d_h = sp.kron(sp.eye(h), d1(w))
    d_v = sp.kron(d1(h), sp.eye(w))
    expected = sp.eye(h * w) + 0.15 * (d_h.T @ sp.diags(a_h.ravel()) @ d_h + d_v.T @ sp.diags(a_v.ravel()) @ d_v)
    assert abs(expected - S.assemble_matrix(a_h, a_v, 0.15)).max() <= 1e-9 * abs(expected).max()


def test_weight_strategies_by_hand():
    g = np.array([[0.0, 0.1, -0.1]])
    eps = 1e-3
    np.testing.assert_array_equal(S.strategy_weights(g, 1, eps, 2.0), 1.0)
    np.testing.assert_allclose(S.strategy_weights(g, 2, eps, 2.0), 1.0 / (np.abs(g) + eps))
    # strategy III takes |windowed gradient|: on a constant gradient field the window changes
    # nothing in the interior (numerator and denominator share the Gaussian mass)
    const = np.full((40, 40), 0.05)
    w3 = S.strategy_weights(const, 3, eps, 2.0)
    mass = S.strategy_weights(np.zeros((40, 40)), 3, eps, 2.0) * eps
    np.testing.assert_allclose(w3, mass / (0.05 * mass + eps))
    np.testing.assert_allclose(w3[20, 20], 1.0 / (0.05 + eps), rtol=1e-6)
    # alternating gradients cancel inside the window: larger weight (smoothed) than strategy II
    alternating = np.tile([0.05, -0.05], (40, 20))
    assert S.strategy_weights(alternating, 3, eps, 2.0)[20, 20] > 10 * S.strategy_weights(alternating, 2, eps, 2.0)[20, 20]
    with pytest.raises(ValueError):
        S.strategy_weights(g, 4, eps, 2.0)


# -- solvers ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("strategy", [1, 2, 3])
def test_constant_image_is_its_own_illumination(strategy):
    t_hat = np.full((17, 26), 0.3)
    for solver in ("direct", "multigrid"):
        np.testing.assert_allclose(S.refine_illumination(t_hat, strategy=strategy, solver=solver), 0.3, atol=1e-9)


def test_refined_illumination_is_a_weighted_average_of_the_initial(small_system):
    """A = I + αL has unit row sums and A⁻¹ ≥ 0 (an M-matrix): t lies within [min t̂, max t̂] and keeps
    its mean (1ᵀA = 1ᵀ)."""
    t_hat, a_h, a_v = small_system
    t = S.solve_direct(t_hat, a_h, a_v, 0.15)
    assert t.min() >= t_hat.min() - 1e-12 and t.max() <= t_hat.max() + 1e-12
    np.testing.assert_allclose(t.mean(), t_hat.mean(), rtol=1e-9)
    assert np.abs(np.diff(t, axis=1)).sum() < np.abs(np.diff(t_hat, axis=1)).sum()


@pytest.fixture(scope="module")
def lime_lowlight():
    folder = shared_path("data", "lime_lowlight")
    return {name: _downscaled(folder / f"{name}.png") for name in LIME_IMAGES}


@pytest.mark.parametrize("name", LIME_IMAGES)
def test_fast_solver_matches_direct_on_lime_images(lime_lowlight, name):
    t_hat = _t_hat(lime_lowlight[name])
    a_h, a_v = S.smoothness_weights(t_hat)
    reference = S.solve_direct(t_hat, a_h, a_v, 0.15)
    info = {}
    fast = S.solve_multigrid(t_hat, a_h, a_v, 0.15, info=info)
    assert _rel(fast, reference) <= 1e-3, info


@pytest.mark.parametrize("crop", ["frame_480x270", "patch_287_lit", "patch_255_dark", "frame103_patch"])
def test_fast_solver_matches_direct_on_night_crops(crop):
    t_hat = _t_hat(_night_crops()[crop])
    a_h, a_v = S.smoothness_weights(t_hat)
    assert _rel(S.solve_multigrid(t_hat, a_h, a_v, 0.15), S.solve_direct(t_hat, a_h, a_v, 0.15)) <= 1e-3


@pytest.mark.parametrize("strategy", [1, 2, 3])
def test_fast_solver_matches_direct_for_other_strategies(lime_lowlight, strategy):
    t_hat = _t_hat(_downscaled(shared_path("data", "lime_lowlight", "1.png"), 150))
    a_h, a_v = S.smoothness_weights(t_hat, strategy=strategy)
    info = {}
    fast = S.solve_multigrid(t_hat, a_h, a_v, 0.15, info=info)
    reference = S.solve_direct(t_hat, a_h, a_v, 0.15)
    # the stopping rule's guaranteed bound (info["residual"] = β/‖t‖ with ‖t − t_ref‖ ≤ β)
    assert np.linalg.norm(fast - reference) <= info["residual"] * np.linalg.norm(fast) * (1 + 1e-6)
    assert _rel(fast, reference) <= 1e-3


def test_energy_bound_is_an_upper_bound_and_exact_at_the_error(small_system):
    """_energy_bound(r, δ) ≥ rᵀA⁻¹r ≥ ‖A⁻¹r‖² for every δ, with equality (first) at δ = A⁻¹r."""
    t_hat, a_h, a_v = small_system
    east, south = _edge_arrays(a_h, a_v, 0.15)
    a = S.assemble_matrix(a_h, a_v, 0.15)
    factors = _bound_factors(east, south)
    work = [np.empty_like(t_hat) for _ in range(4)]
    rng = np.random.default_rng(2)
    for _ in range(5):
        r = rng.standard_normal(t_hat.shape)
        e = sp.linalg.spsolve(a.tocsc(), r.ravel())
        energy = float(r.ravel() @ e)
        assert np.linalg.norm(e) ** 2 <= energy * (1 + 1e-12)
        for delta in (np.zeros_like(r), rng.standard_normal(r.shape), e.reshape(r.shape) * 0.7):
            assert _energy_bound(r, delta, east, south, factors, *work) >= energy * (1 - 1e-9)
        np.testing.assert_allclose(_energy_bound(r, e.reshape(r.shape), east, south, factors, *work), energy,
                                   rtol=1e-8)


def test_fast_solver_is_repeatable_and_handles_a_black_image():
    t_hat = _t_hat(_night_crops()["patch_255_dark"])
    a_h, a_v = S.smoothness_weights(t_hat)
    np.testing.assert_array_equal(S.solve_multigrid(t_hat, a_h, a_v, 0.15), S.solve_multigrid(t_hat, a_h, a_v, 0.15))
    zero = np.zeros((40, 50))
    assert (S.solve_multigrid(zero, *S.smoothness_weights(zero), 0.15) == 0).all()


def test_same_bits_on_one_and_two_threads():
    """Large levels run on numba's threads in fixed pieces: the output must not depend on the count
    (the frame is large enough for the threaded sweeps, reductions and bound on its first two levels)."""
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has a single thread here (NUMBA_NUM_THREADS=1 or one core)")
    frame = cv2.resize(cv2.imread(str(shared_path("data", "uavdark135_person11", "00001.jpg"))), (400, 300),
                       interpolation=cv2.INTER_AREA)
    assert 300 * 400 // 4 >= PARALLEL_MIN
    saved = numba.get_num_threads()
    try:
        outputs = []
        for threads in (1, 2):
            numba.set_num_threads(threads)
            outputs.append((LIME().illumination(frame), LIME()(frame)))
    finally:
        numba.set_num_threads(saved)
    np.testing.assert_array_equal(outputs[0][0], outputs[1][0])
    np.testing.assert_array_equal(outputs[0][1], outputs[1][1])


@pytest.mark.parametrize("shape", [(1, 9), (9, 1), (2, 2), (3, 50), (64, 2)])
def test_degenerate_shapes(shape):
    t_hat = np.random.default_rng(1).random(shape)
    ref = S.refine_illumination(t_hat, solver="direct")
    assert _rel(S.refine_illumination(t_hat), ref) <= 1e-6



def test_measurement_api_times_the_same_solves(lime_lowlight):
    """What ``toolkit bench lime`` times and reports, through enhancers.lime.measure."""
    problem = measure.Problem.from_bgr(lime_lowlight["1"][:60, :80])
    np.testing.assert_array_equal(problem.t_hat, _t_hat(lime_lowlight["1"][:60, :80]))
    reference = measure.timed_refinement(problem, "reference")()
    assert _rel(measure.timed_refinement(problem, "loop port")(), reference) <= 1e-9
    assert _rel(measure.timed_refinement(problem, "multigrid")(), reference) <= 1e-3
    loop, vectorised = (measure.timed_assembly(problem, m)() for m in ("loop port", "vectorised"))
    assert abs(loop - vectorised).max() <= 1e-9 * abs(vectorised).max()
    accuracy = measure.multigrid_accuracy(problem)
    assert accuracy.iterations >= 1 and 0 < accuracy.guaranteed <= 1e-3 and accuracy.relative_error <= 1e-3
    assert set(measure.REFINEMENTS) == {"loop port", "reference", "multigrid"}


# -- the enhancer ----------------------------------------------------------------------------------
def test_registered_and_brightens_a_dark_image(lime_lowlight):
    enhancer = create_enhancer("lime")
    assert isinstance(enhancer, LIME) and not enhancer.learned and enhancer.num_parameters == 0
    image = lime_lowlight["1"]
    out = enhancer(image)
    assert out.shape == image.shape and out.dtype == np.uint8
    assert out.mean() > 1.5 * image.mean()


def test_enhancer_formula_and_solvers_agree(lime_lowlight):
    image = lime_lowlight["6"][:120, :150]
    direct = LIME(solver="direct")
    t = np.maximum(direct.illumination(image), 1e-3) ** 0.8
    expected = np.round(np.clip(image / 255.0 / t[..., None], 0, 1) * 255).astype(np.uint8)
    np.testing.assert_array_equal(direct(image), expected)
    diff = np.abs(LIME()(image).astype(int) - expected.astype(int))
    assert diff.max() <= 2 and diff.mean() < 0.05


def test_black_image_stays_finite_and_black():
    out = LIME()(np.zeros((20, 30, 3), np.uint8))
    assert (out == 0).all()


def test_denoise_option_runs_and_smooths(lime_lowlight):
    image = lime_lowlight["7"][:100, :100]
    plain, denoised = LIME()(image), LIME(denoise=True)
    assert denoised.denoiser in ("bm3d", "fastNlMeansDenoising")
    out = denoised(image)
    assert out.shape == image.shape and out.dtype == np.uint8
    lap = lambda x: np.abs(cv2.Laplacian(cv2.cvtColor(x, cv2.COLOR_BGR2GRAY), cv2.CV_64F)).mean()
    assert lap(out) < lap(plain)


def test_bad_parameters_are_refused():
    with pytest.raises(ToolkitError):
        LIME(strategy=4)
    with pytest.raises(ToolkitError):
        LIME(solver="magic")
    with pytest.raises(ToolkitError):
        LIME(alpha=0)
