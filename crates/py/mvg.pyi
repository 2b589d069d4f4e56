"""mvg — multi-view geometry: matching tensors, projective reconstruction, autocalibration.

Conventions (one for the whole library): cameras ``λ x = P X``; centres by cofactors
``C[k] = (-1)^k det(P without column k)``; epipoles ``e_i^j = P_j C_i``; every matching tensor
is a single 4×4 minor of the stacked cameras, so tensor scales are mutually consistent.
Pixels: x right, y down. Arrays are float64; NaN marks a missing observation.
Bad input raises ``ValueError``; degenerate data raise ``DegenerateError``.
"""

from os import PathLike
from typing import Any, Literal, Optional, Sequence, Tuple, Union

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
    metric frame (``P ≃ K [R | t]``, ``det R = +1``), and ``stats``."""

    def __init__(
        self,
        P: ArrayLike,
        X: ArrayLike,
        K: Optional[ArrayLike] = None,
        R: Optional[ArrayLike] = None,
        t: Optional[ArrayLike] = None,
        stats: Optional[dict[str, Any]] = None,
    ) -> None: ...
    @property
    def P(self) -> _F: ...
    @property
    def X(self) -> _F: ...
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
