"""mvg — multi-view geometry: matching tensors, projective reconstruction, autocalibration.

Conventions (one for the whole library): cameras ``λ x = P X``; centres by cofactors
``C[k] = (-1)^k det(P without column k)``; epipoles ``e_i^j = P_j C_i``; every matching tensor
is a single 4×4 minor of the stacked cameras, so tensor scales are mutually consistent.
Pixels: x right, y down. Arrays are float64; NaN marks a missing observation.
Bad input raises ``ValueError``; degenerate data raise ``DegenerateError``.
"""

from os import PathLike
from typing import Any, Literal, Optional, Sequence, Tuple, TypedDict, Union

from typing_extensions import Unpack

import numpy as np
from numpy.typing import ArrayLike, NDArray

__version__: str

_Path = Union[str, PathLike[str]]
_F = NDArray[np.float64]

class DegenerateError(RuntimeError):
    """The data are degenerate for the method, or the method failed; the message says what
    is degenerate and what would fix it."""

class Reconstruction:
    """Cameras ``P (m, 3, 4)`` to pixels (NaN blocks for unreconstructed views), points
    ``X (n, 4)`` homogeneous (NaN rows for unreconstructed tracks), ``K, R, t`` per view in a
    metric frame (``P ≃ K [R | t]``, ``det R = +1``), lines ``L (L, 2, 4)``, each as two
    homogeneous points spanning it (NaN blocks for unreconstructed lines, shape ``(0, 2, 4)``
    without line tracks), and ``stats``."""

    def __init__(
        self,
        P: ArrayLike,
        X: ArrayLike,
        K: Optional[ArrayLike] = None,
        R: Optional[ArrayLike] = None,
        t: Optional[ArrayLike] = None,
        stats: Optional[dict[str, Any]] = None,
        L: Optional[ArrayLike] = None,
    ) -> None: ...
    @property
    def P(self) -> _F: ...
    @property
    def X(self) -> _F: ...
    @property
    def L(self) -> _F: ...
    @property
    def K(self) -> Optional[_F]: ...
    @property
    def R(self) -> Optional[_F]: ...
    @property
    def t(self) -> Optional[_F]: ...
    @property
    def frame(self) -> Literal["projective", "metric"]: ...
    @property
    def stats(self) -> dict[str, Any]: ...
    def save(self, path: _Path) -> None:
        """Write the reconstruction file (JSON); it appears complete or not at all."""
    @staticmethod
    def load(path: _Path) -> "Reconstruction": ...
    def to_json(self) -> str: ...
    @staticmethod
    def from_json(text: str) -> "Reconstruction": ...

def load_tracks(path: _Path, format: Literal["auto", "vgg", "viff", "matrix", "csv"] = "auto") -> _F:
    """Read a track file into an array ``(m, n, 2)``, NaN where a track is not seen."""

def load_lines(path: _Path) -> _F:
    """Read VGG line matches (a folder with ``*nview-lines`` and ``*.lines``, or the
    ``*nview-lines`` file) into ``(m, L, 4)`` segments ``x0, y0, x1, y1``, NaN where not seen."""

def detect_track_format(path: _Path) -> Literal["vgg", "viff", "matrix", "csv"]:
    """The format ``load_tracks(path)`` chooses with ``format="auto"``."""

def save_tracks(path: _Path, x: ArrayLike) -> None:
    """Write tracks ``(m, n, 2)`` as csv (``view,track,x,y``, 0-based ids)."""

def fundamental_from_cameras(Pi: ArrayLike, Pj: ArrayLike) -> _F:
    """``F_ji`` (3, 3) with ``x_jᵀ F x_i = 0``; ``F[b][a] = (-1)^(a+b) det[Pi without row a; Pj without row b]``
    (equal to ``[e_i^j]× Pj Pi⁺``, scale included)."""

def trifocal_from_cameras(Pi: ArrayLike, Pj: ArrayLike, Pk: ArrayLike) -> _F:
    """``T[a][b][c] = (-1)^a det[Pi without row a; row b of Pj; row c of Pk]``, shape (3, 3, 3), based in view i."""

def quadrifocal_from_cameras(P1: ArrayLike, P2: ArrayLike, P3: ArrayLike, P4: ArrayLike) -> _F:
    """``Q[a][b][c][d] = det[row a of P1; row b of P2; row c of P3; row d of P4]``, shape (3, 3, 3, 3)."""

def epipole(Pi: ArrayLike, Pj: ArrayLike) -> _F:
    """``e_i^j = Pj C_i`` (3,): the image of centre i in view j."""

def homography_from_cameras(Pi: ArrayLike, Pj: ArrayLike, plane: ArrayLike) -> _F:
    """``H`` (3, 3) with ``x_j ≃ H x_i`` for points on the plane ``plane · X = 0``."""

def transfer_point(T: ArrayLike, xi: ArrayLike, xj: ArrayLike) -> _F:
    """Transfer homogeneous points ``xi, xj`` into view k through a trifocal tensor based in view i."""

def transfer_line(T: ArrayLike, lj: ArrayLike, lk: ArrayLike) -> _F:
    """Line transfer ``l_i ≃ T(·, l_j, l_k)`` (3,) through a trifocal tensor based in view i."""

def cameras_from_trifocal(T: ArrayLike) -> _F:
    """Cameras (3, 3, 4), ``P_i = [I | 0]``, whose trifocal tensor equals ``T`` (consistent T)."""

def cameras_from_quadrifocal(Q: ArrayLike) -> _F:
    """Four cameras (4, 3, 4) consistent with the quadrifocal tensor ``Q`` (up to a world homography)."""

def decompose_essential(E: ArrayLike) -> list[Tuple[_F, _F]]:
    """The four ``(R, t)`` with ``[t]× R ∝ E`` (``X_j = R X_i + t``, ``‖t‖ = 1``); pick by cheirality."""

def update_fundamental(F: ArrayLike, xi: ArrayLike, xj: ArrayLike, *, sigma: float = 1.0) -> Tuple[_F, dict[str, float]]:
    """One differential (tracking) update of ``F`` from correspondences of the new pair: one SQP
    step of the optimal estimator. ``info``: ``det_residual``, ``sampson_cost``."""

def camera_center(P: ArrayLike) -> _F:
    """Centre (4,) by cofactors, ``P C = 0``; ``[I | 0]`` gives ``(0, 0, 0, -1)``."""

def decompose_camera(P: ArrayLike) -> Tuple[_F, _F, _F, float]:
    """``P = s K [R | t]`` by RQ: returns ``(K, R, t, s)`` with ``det R = +1``, ``diag K > 0``, ``K[2,2] = 1``."""

def compose_camera(K: ArrayLike, R: ArrayLike, t: ArrayLike) -> _F:
    """``K [R | t]`` (3, 4)."""

def standardizing_transform(points: ArrayLike, scheme: Literal["hartley", "unit_box"] = "hartley") -> _F:
    """Image transform ``T`` (3, 3): Hartley (centroid 0, mean distance √2) or Triggs' unit box."""

def triangulate(P: ArrayLike, x: ArrayLike) -> Tuple[_F, _F]:
    """Linear triangulation of every track: returns ``X (n, 4)`` (NaN rows for tracks seen in
    fewer than 2 views) and ``depths (m, n)`` with ``λ (u, v, 1) = P X``."""

def resect(X: ArrayLike, x: ArrayLike) -> Tuple[_F, _F]:
    """DLT resection from ≥ 6 non-coplanar points ``X (n, 3)`` and pixels ``x (n, 2)``: ``(P, depths)``."""

def reprojection_stats(P: ArrayLike, X: ArrayLike, x: ArrayLike) -> dict[str, float]:
    """``observations``, ``normalized_cost_px = sqrt(E/2V)``, ``rms_point_px = sqrt(E/V)``,
    ``mean_error_px``, ``median_error_px``, ``max_error_px``, ``sum_squared_px2``, ``at_infinity``."""

def normalized_cost(P: ArrayLike, X: ArrayLike, x: ArrayLike) -> float:
    """``sqrt(E / 2V)`` in px."""

def rms_point(P: ArrayLike, X: ArrayLike, x: ArrayLike) -> float:
    """``sqrt(E / V)`` in px."""

def align_similarity(src: ArrayLike, dst: ArrayLike) -> Tuple[float, _F, _F]:
    """Umeyama: ``(s, R, t)`` minimizing ``Σ ‖s R src + t − dst‖²``."""

def align_projective(src: ArrayLike, dst: ArrayLike) -> _F:
    """4×4 ``H`` minimizing the 3D distance ``Σ ‖dehom(H src) − dst‖²``; ``src (n, 4)``, ``dst (n, 3)``."""

def compare_to_truth(X: ArrayLike, X_true: ArrayLike, alignment: Literal["projective", "similarity"] = "projective") -> dict[str, Any]:
    """3D error after alignment: ``rms_3d``, ``max_3d``, ``scene_size``, ``error_3d_percent``, ``points_used``, ``aligned_by``, ``transform``."""

def ml_residual_floor(sigma: float, d: int, n: int) -> float:
    """``σ sqrt(1 − d/N)``: the residual RMS of a maximum-likelihood fit with d parameters on N measurements."""

def projective_dof(m: int, n: int) -> int:
    """``11 m + 3 n − 15``."""

def synth(
    protocol: Literal["lateral", "toward", "circular", "arc", "cone", "plane", "critical", "pose", "calibrated"],
    views: Optional[int] = None,
    points: Optional[int] = None,
    noise: Optional[float] = None,
    seed: int = 0,
    outliers: float = 0.0,
    outlier_px: float = 50.0,
    missing: Optional[float] = None,
    track_length: Optional[float] = None,
) -> dict[str, Any]:
    """A seeded scene: ``x``, ``x_clean`` (m, n, 2), ``P`` (m, 3, 4), ``K``, ``R`` (m, 3, 3), ``t`` (m, 3),
    ``X`` (n, 3), ``image_size``, ``plane``, ``outliers``."""

# --- Estimation of matching tensors from correspondences ---------------------------------------
#
# Every estimator takes pixel points ``(n, 2)`` (any array-like of float64), standardizes
# internally and returns ``(model, info)``: the model in pixels scaled to unit Frobenius norm,
# and a dict with ``method``, ``correspondences``, ``cost`` (Σ d²/σ² over the inliers, or all
# correspondences), ``rms_px`` (√mean d², px), ``iterations``, ``warnings`` (list of str) and,
# when the method produces them: ``inliers`` (bool (n,)) and ``inlier_count`` (robust),
# ``roots`` ((k, 3, 3): every 7-point / 5-point root), ``covariance`` (first-order, of the
# model entries row-major in the returned gauge; the 5 pose parameters for E), ``summary``
# (dict of the refinement: iterations, accepted_steps, rejected_steps, initial_cost,
# final_cost, termination, converged, groups, model_dof), ``search`` (dict of the robust
# search: trials, models_evaluated, residual_evaluations, consensus_inliers, score,
# termination ("confidence", "prosac" or "max_trials") and its message, …), ``degeneracy``
# (dict: H-versus-F model selection of robust F), ``corrected`` ((2, n, 2): the exactly
# consistent pairs x̂_i, x̂_j of direct fits), ``R``, ``t`` (essential) and ``cameras``
# (trifocal (3, 3, 4), quadrifocal (4, 3, 4)). The dict is the library's serialized report:
# nested lists of numbers or booleans become arrays.
#
# Keyword options (all keyword-only), each taken only by the methods that use it — any other
# raises ``ValueError`` naming it: ``sigma`` image noise σ in px (every method: scales costs,
# covariances and the robust threshold); ``optimal`` "direct" (gold standard) or "reduced"
# (Sampson), for the optimal two-view methods and the robust refit; ``loss`` of the optimal
# methods, "squared", "huber", "cauchy" (scale ``loss_scale`` σ-units) or "total" (total
# distribution, β = ``loss_scale``); ``max_iterations`` of the optimal fit or refit; robust
# search (and the 5-point start of the optimal E): ``seed``, ``confidence``, ``max_trials``
# (hypotheses), ``threshold_quantile`` (inlier threshold t² = χ²_r(q)), ``scores`` (n,) PROSAC
# quality, higher = better, ``sprt``, ``local_optimization``; robust only: ``refine`` (run the
# total-distribution M-estimator after the search; with ``refine=False`` the refit's
# ``optimal`` and ``max_iterations`` are refused); robust F only: ``parallax_gate`` (drop
# matches implying a point behind a camera or at a camera centre, or lying along their
# epipolar line far outside the scene's relief; counts in
# ``info["degeneracy"]["parallax_gated"]`` and ``["relief_gated"]``).
# Bad input raises ``ValueError`` naming the argument; degenerate data ``DegenerateError``.

_Loss = Literal["squared", "huber", "cauchy", "total"]
_Optimal = Literal["direct", "reduced"]
_Gate = Union[bool, Literal["off", "cheirality", "depth_and_relief"]]

class _FitOptions(TypedDict, total=False):
    """Options of the optimal fits and the robust search, as described above; defaults:
    ``sigma=1.0``, ``loss="squared"``, ``loss_scale=1.0``, ``max_iterations=100``, ``seed=0``,
    ``confidence=0.999``, ``max_trials=10000``, ``threshold_quantile=0.99``, ``scores=None``,
    ``refine=True``, ``sprt=True``, ``local_optimization=True``."""

    sigma: float
    loss: _Loss
    loss_scale: float
    max_iterations: int
    seed: int
    confidence: float
    max_trials: int
    threshold_quantile: float
    scores: Optional[ArrayLike]
    refine: bool
    sprt: bool
    local_optimization: bool

class _TwoViewOptions(_FitOptions, total=False):
    """``_FitOptions`` and ``optimal`` (default "direct")."""

    optimal: _Optimal

class _FundamentalOptions(_TwoViewOptions, total=False):
    """``_TwoViewOptions`` and ``parallax_gate`` (default "depth_and_relief", also ``True``)."""

    parallax_gate: _Gate

def estimate_fundamental(
    xi: ArrayLike,
    xj: ArrayLike,
    method: Literal["8point", "7point", "optimal", "robust"] = "8point",
    **options: Unpack[_FundamentalOptions],
) -> Tuple[_F, dict[str, Any]]:
    """Fundamental matrix ``F`` (3, 3), ``x_jᵀ F x_i = 0``, unit Frobenius norm, largest entry positive.

    "7point": exactly 7 pairs, ``F`` = first root, ``info["roots"]`` all (1 or 3); "8point":
    normalized, rank 2; "optimal": gold standard / Sampson with ``info["covariance"]`` the 9×9
    covariance of ``F.ravel()`` (rank 7); "robust": LO-MSAC + DEGENSAC + GRIC, then the
    total-distribution M-estimator (``info["inliers"]``, ``"search"``, ``"degeneracy"``).
    "7point" and "8point" take only ``sigma``; "optimal" also ``optimal``, ``loss``,
    ``loss_scale``, ``max_iterations``; "robust" the search options, ``refine``,
    ``parallax_gate`` and (refining) ``optimal``, ``max_iterations``."""

def estimate_homography(
    xi: ArrayLike,
    xj: ArrayLike,
    method: Literal["dlt", "optimal", "robust"] = "dlt",
    **options: Unpack[_TwoViewOptions],
) -> Tuple[_F, dict[str, Any]]:
    """Plane homography ``H`` (3, 3), ``x_j ≃ H x_i``, unit Frobenius norm, ``H[2, 2] > 0``;
    "optimal" gives the 9×9 covariance of ``H.ravel()`` (rank 8). Options by method as for
    ``estimate_fundamental`` ("dlt" like "8point"), without ``parallax_gate``."""

def estimate_essential(
    xi: ArrayLike,
    xj: ArrayLike,
    K: ArrayLike,
    method: Literal["5point", "8point", "optimal", "robust"] = "8point",
    *,
    K2: Optional[ArrayLike] = None,
    **options: Unpack[_TwoViewOptions],
) -> Tuple[_F, dict[str, Any]]:
    """Essential matrix ``E = [t]× R`` (3, 3, unit norm) with ``x̂_jᵀ E x̂_i = 0``, ``x̂ = K⁻¹ x``
    (``K2`` for view j, default ``K``); ``info["R"]``, ``info["t"]``: ``X_j = R X_i + t`` chosen by
    cheirality. "5point" needs exactly 5 pairs (all roots in ``info["roots"]``, calibrated).
    "optimal" takes the options of the optimal fit and the search options of its 5-point start;
    "robust" those of ``estimate_homography``'s "robust"."""

def estimate_trifocal(
    xi: ArrayLike,
    xj: ArrayLike,
    xk: ArrayLike,
    method: Literal["linear", "algebraic", "optimal", "robust"] = "linear",
    **options: Unpack[_FitOptions],
) -> Tuple[_F, dict[str, Any]]:
    """Trifocal tensor ``T`` (3, 3, 3) based in view i, unit norm, from ≥ 7 point triples;
    ``info["cameras"]`` (3, 3, 4) reproduce it by ``trifocal_from_cameras``. "linear" enforces no
    internal constraint; "algebraic" and "optimal" give a consistent tensor; "robust" runs
    LO-MSAC, then the optimal fit (total-distribution kernel) on the search's inliers and on the
    triples consistent with both robust two-view geometries, keeping the lower truncated cost;
    ``info["inliers"]`` is its mask. "linear" and "algebraic" take only ``sigma``; "optimal"
    also ``loss``, ``loss_scale``, ``max_iterations`` (it has no reduced form); "robust" the
    search options, ``refine`` and (refining) ``max_iterations``."""

def estimate_quadrifocal(
    x1: ArrayLike,
    x2: ArrayLike,
    x3: ArrayLike,
    x4: ArrayLike,
    method: Literal["linear"] = "linear",
    *,
    sigma: float = 1.0,
) -> Tuple[_F, dict[str, Any]]:
    """Quadrifocal tensor ``Q`` (3, 3, 3, 3), unit norm, linear from ≥ 6 point quadruples;
    ``info["cameras"]`` (4, 3, 4) when cameras can be recovered (else a warning)."""

def estimate_fundamental_batch(
    xis: ArrayLike,
    xjs: ArrayLike,
    method: Literal["8point", "7point", "optimal", "robust"] = "8point",
    **options: Unpack[_FundamentalOptions],
) -> Tuple[_F, dict[str, Any]]:
    """``estimate_fundamental`` on each of B pairs ``xis``, ``xjs`` (B, n, 2), in parallel with the
    GIL released; ``Fs`` (B, 3, 3) equal to the single calls (same options, same seed).

    ``info``: ``method``, ``cost``, ``rms_px`` (B,), ``iterations`` (B,) int, ``ok`` (B,) bool,
    ``errors`` (list of str or None); "robust" adds ``inliers`` (B, n) bool, ``inlier_count`` (B,).
    A failing pair gives a NaN matrix and its message, and does not fail the batch."""

def estimate_homography_batch(
    xis: ArrayLike,
    xjs: ArrayLike,
    method: Literal["dlt", "optimal", "robust"] = "dlt",
    **options: Unpack[_TwoViewOptions],
) -> Tuple[_F, dict[str, Any]]:
    """``estimate_homography`` on each of B pairs (B, n, 2), in parallel; ``info`` as for
    ``estimate_fundamental_batch``."""

def factorize(
    x: ArrayLike,
    *,
    standardization: Literal["hartley", "unit_box", "none"] = "hartley",
    chain: Literal["serial", "parallel", "tree"] = "serial",
    key: int = 0,
    pair_method: Literal["8point", "optimal", "robust"] = "8point",
    joint: bool = False,
    sigma: float = 1.0,
    seed: int = 0,
    start: Literal["chain", "affine"] = "chain",
    balancing: Literal["measurement", "depths", "none"] = "measurement",
    rank4: Literal["auto", "svd", "subspace"] = "auto",
    iterations: int = 0,
    tolerance: float = 1e-6,
) -> Tuple[_F, _F, dict[str, Any]]:
    """Projective factorization (Sturm–Triggs) of complete tracks ``x (m, n, 2)`` in pixels.

    Returns ``(P (m, 3, 4), X (n, 4), info)`` with ``λ (u, v, 1)ᵀ = P_i X_p`` up to a 4×4
    homography: depths chained through the views from F and epipoles (or ``start="affine"``),
    balancing, rank-4 factorization, optional ``iterations`` of depth re-estimation, then
    un-standardized. ``info``: ``depths``, ``conditioning`` (σ1/σ4),
    ``rank_gap`` (σ4/σ5), ``mean_error_px``, ``normalized_cost_px``, ``history_px``,
    ``links``, ``warnings``, … A track missing in some view raises ``ValueError``."""

def bundle_adjust(
    P: ArrayLike,
    X: ArrayLike,
    x: ArrayLike,
    *,
    loss: Literal["squared", "huber", "cauchy"] = "squared",
    loss_scale: float = 1.0,
    sigma: float = 1.0,
    max_iterations: int = 100,
    reduced: Literal["auto", "dense", "sparse"] = "auto",
) -> Tuple[_F, _F, dict[str, Any]]:
    """Projective bundle adjustment of cameras ``P (m, 3, 4)`` and homogeneous points
    ``X (n, 4)`` against tracks ``x (m, n, 2)`` (pixels, NaN where unseen): minimizes
    ``Σ ρ(‖x_ij − dehom(P_i X_j)‖² / σ²)`` by Levenberg–Marquardt on the reduced camera system
    (dense or sparse Cholesky), the projective gauge fixed by one held and one restricted camera.

    Returns ``(P, X, info)`` (unit-norm, in the input's frame); ``info``: ``observations``,
    ``normalized_cost_px`` (``sqrt(E / 2V)``), ``rms_point_px``, ``per_view_rms_px``,
    ``iterations``, ``termination``, ``fixed_view``, ``restricted_view``, ``summary``. Every
    row of ``X`` must be finite (``ValueError``); a track seen in fewer than two views, a view
    with fewer than 6 observations or an unconverged search raise ``mvg.DegenerateError``."""

def factorize_lines(
    x: ArrayLike,
    segments: ArrayLike,
    *,
    standardization: Literal["hartley", "none"] = "hartley",
    chain: Literal["serial", "parallel", "tree"] = "serial",
    key: int = 0,
    pair_method: Literal["8point", "optimal", "robust"] = "8point",
    sigma: float = 1.0,
    seed: int = 0,
    rank4: Literal["auto", "svd", "subspace"] = "auto",
    iterations: int = 0,
) -> Tuple[_F, _F, _F, dict[str, Any]]:
    """Points ``x (m, n, 2)`` and line segments ``segments (m, L, 4)`` (x0, y0, x1, y1) factorized
    together (CVPR'96): via-points transferred along the F chain, joint balancing, rank 4.

    Returns ``(P (m, 3, 4), X (n, 4), L (L, 2, 4), info)``, each line as two homogeneous points;
    ``info``: ``point_error_px``, ``line_error_px``, ``flagged`` (near-epipolar-plane lines with
    the reason), ``links``, ``factorizations``, ``warnings`` (iterations stopped by the
    false-solution guard)."""
