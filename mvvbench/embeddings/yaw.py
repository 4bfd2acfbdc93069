"""The performer's facing (yaw about world +Z): read from the root rotation, set on it, and
estimated from spatial histograms.

A rotation-invariant descriptor cannot tell which way the performer faces, yet the root's
(hips') local rotation carries it. The spatial histogram is not invariant: turning the
performer by ``alpha`` about the vertical axis through the centroid moves every bin's content
``alpha N / (2 pi)`` columns towards higher longitude (docs/conventions.md: longitude about +Z
from +X towards +Y; columns = longitude). So a query frame's yaw is a training frame's known
yaw plus the circular column shift that best aligns their histograms.

Yaw here is the twist of a rotation about world +Z: writing ``q = Rz(yaw) * swing`` with a
swing about a horizontal axis, ``yaw = 2 atan2(q_z, q_w)``. Left-multiplying by ``Rz(d)`` adds
``d`` to it, and the swing (the tilt) is kept when the yaw is changed. Quaternions are wxyz.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mvvbench.skeleton import quaternion as quat

_CORRELATION_CHUNK_ELEMENTS = 1 << 24  # query x reference x longitude correlations held at once


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles in radians wrapped into [-pi, pi)."""
    return (np.asarray(angle, dtype=np.float64) + np.pi) % (2 * np.pi) - np.pi


def yaw_of(q: np.ndarray) -> np.ndarray:
    """(...,) radians in [-pi, pi): the twist about world +Z of (..., 4) wxyz rotations."""
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise ValueError(f"expected rotations of shape (..., 4) wxyz, got {q.shape}")
    return wrap_angle(2.0 * np.arctan2(q[..., 3], q[..., 0]))


def about_vertical(yaw: np.ndarray) -> np.ndarray:
    """(..., 4) wxyz rotations by ``yaw`` (...,) radians about world +Z."""
    half = 0.5 * np.asarray(yaw, dtype=np.float64)
    zero = np.zeros_like(half)
    return np.stack([np.cos(half), zero, zero, np.sin(half)], axis=-1)


def with_yaw_of(q: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(..., 4) unit wxyz: each rotation of ``q`` with its yaw replaced by ``yaw`` (...,) radians, tilt kept."""
    q = quat.normalise(q)
    return quat.multiply(about_vertical(np.asarray(yaw, dtype=np.float64) - yaw_of(q)), q)


def with_root_yaw(rotations: np.ndarray, yaw: np.ndarray | float) -> np.ndarray:
    """(F, 21, 4) local rotations whose root (joint 0) faces ``yaw`` (F,) or scalar radians; others unchanged."""
    rotations = np.array(rotations, dtype=np.float64)
    if rotations.ndim != 3 or rotations.shape[-1] != 4:
        raise ValueError(f"expected local rotations (F, J, 4) wxyz, got {rotations.shape}")
    yaw = np.broadcast_to(np.asarray(yaw, dtype=np.float64), rotations.shape[:1])
    rotations[:, 0] = with_yaw_of(rotations[:, 0], yaw)
    return rotations


def facing_free(rotations: np.ndarray) -> np.ndarray:
    """(F, 21, 4) local rotations with the root's yaw removed (root faces yaw 0, tilt kept)."""
    return with_root_yaw(rotations, 0.0)


def _check_histograms(histograms: np.ndarray, name: str) -> np.ndarray:
    if np.ndim(histograms) != 4 or len(histograms) == 0:
        raise ValueError(f"expected {name} of shape (F > 0, shells, N, N), got {np.shape(histograms)}")
    return histograms


def longitude_spectra(
    histograms: np.ndarray, *, frames: np.ndarray | None = None, latitude_bands: int | None = None, chunk_frames: int = 256
) -> np.ndarray:
    """The DFT along longitude of every latitude row (or band of rows), read in chunks.

    Args:
        histograms: (F, shells, rows, N) spatial histograms, may be memory-mapped.
        frames: (M,) indices of the frames to transform (default: all), read ``chunk_frames`` at a time.
        latitude_bands: sum the latitude rows into this many contiguous bands first (fewer
            correlations to compute; longitude resolution is kept), or None for every row.
        chunk_frames: frames converted to float64 at once.

    Returns:
        (M, shells * bands, N // 2 + 1) complex128.
    """
    histograms = _check_histograms(histograms, "histograms")
    _, shells, rows, columns = np.shape(histograms)
    frames = np.arange(len(histograms)) if frames is None else np.asarray(frames, dtype=np.int64)
    bands = rows if latitude_bands is None else int(latitude_bands)
    if not 1 <= bands <= rows:
        raise ValueError(f"latitude_bands must lie in [1, {rows}], got {latitude_bands}")
    edges = np.linspace(0, rows, bands + 1).round().astype(np.int64)
    out = np.empty((len(frames), shells * bands, columns // 2 + 1), dtype=np.complex128)
    for start in range(0, len(frames), chunk_frames):
        block = np.asarray(histograms[frames[start : start + chunk_frames]], dtype=np.float64)
        if bands != rows:
            block = np.add.reduceat(block, edges[:-1], axis=2)
        out[start : start + len(block)] = np.fft.rfft(block.reshape(len(block), shells * bands, columns), axis=-1)
    return out


def _peak_offset(left: np.ndarray, centre: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Sub-bin offset in [-0.5, 0.5] of a parabola's vertex through three samples around a maximum."""
    curvature = left - 2.0 * centre + right
    safe = np.where(curvature < 0, curvature, -1.0)
    return np.where(curvature < 0, np.clip(0.5 * (left - right) / safe, -0.5, 0.5), 0.0)


def _rfft_weights(columns: int) -> np.ndarray:
    """Parseval weights of a real signal's rfft bins: the bins other than DC (and Nyquist) count twice."""
    weights = np.full(columns // 2 + 1, 2.0)
    weights[0] = 1.0
    if columns % 2 == 0:
        weights[-1] = 1.0
    return weights


@dataclass(frozen=True)
class AlignmentReference:
    """Reference spectra laid out once for :func:`aligned_distances` (a live estimate aligns every
    frame with the same training frames; laying them out took most of a frame's alignment).

    Attributes:
        conjugate: (N // 2 + 1, R, T) complex, the conjugated spectra, frequency-major.
        squared: (T,) float64 squared norms of the reference histograms (Parseval).
        rows: R, spectra rows (shells x latitude bands).
    """

    conjugate: np.ndarray
    squared: np.ndarray
    rows: int

    @classmethod
    def of(cls, reference: np.ndarray, *, columns: int) -> AlignmentReference:
        """From (T > 0, R, N // 2 + 1) complex ``longitude_spectra``."""
        if reference.ndim != 3 or reference.shape[-1] != columns // 2 + 1 or len(reference) == 0:
            raise ValueError(f"expected reference spectra (F > 0, R, {columns // 2 + 1}), got {reference.shape}")
        squared = np.einsum("trf,f->t", np.abs(reference) ** 2, _rfft_weights(columns) / columns)
        return cls(np.ascontiguousarray(np.transpose(reference.conj(), (2, 1, 0))), squared, reference.shape[1])

    def __len__(self) -> int:
        return len(self.squared)


def aligned_distances(query: np.ndarray, reference: np.ndarray | AlignmentReference, *, columns: int) -> tuple[np.ndarray, np.ndarray]:
    """Rotation-aligned distances between two sets of spatial histograms, from their spectra.

    For every query and reference frame, the circular shift ``s`` along longitude minimising
    ``|query - roll(reference, s)|`` (sum over shells, latitude rows and columns; found as the
    peak of the circular cross-correlation, refined to a fraction of a column by a parabola).

    Args:
        query: (M, R, N // 2 + 1) complex, ``longitude_spectra`` of the query histograms.
        reference: (T, R, N // 2 + 1) complex, those of the reference histograms, or the
            :class:`AlignmentReference` of them.
        columns: N, the longitude columns of the histograms.

    Returns:
        distances (M, T) float64 Euclidean at the best whole-column shift, and
        shifts (M, T) float64 in columns, in [-N/2, N/2): ``query ~ roll(reference, shift)``,
        i.e. the query is the reference turned by ``shift * 2 pi / N`` radians about +Z.
    """
    frequencies = columns // 2 + 1
    if query.ndim != 3 or query.shape[-1] != frequencies or len(query) == 0:
        raise ValueError(f"expected query spectra (F > 0, R, {frequencies}), got {query.shape}")
    if not isinstance(reference, AlignmentReference):
        reference = AlignmentReference.of(reference, columns=columns)
    if query.shape[1] != reference.rows:
        raise ValueError(f"query spectra {query.shape} and the reference's {reference.rows} rows differ")
    query_sq = np.einsum("mrf,f->m", np.abs(query) ** 2, _rfft_weights(columns) / columns)
    reference_sq, reference_t = reference.squared, reference.conjugate  # (T,), (f, R, T)
    M, T = len(query), len(reference)
    distances = np.empty((M, T))
    shifts = np.empty((M, T))
    rows = max(1, _CORRELATION_CHUNK_ELEMENTS // (T * max(columns, query.shape[1])))
    for start in range(0, M, rows):
        stop = min(M, start + rows)
        chunk = np.ascontiguousarray(np.transpose(query[start:stop], (2, 0, 1)))  # (f, m, R)
        cross = np.transpose(np.matmul(chunk, reference_t), (1, 2, 0))  # (m, T, f)
        # correlation[s] = sum_j query[j] reference[j - s]: the query matches the reference rolled by s.
        correlation = np.fft.irfft(cross, n=columns, axis=-1)
        best = np.argmax(correlation, axis=-1)
        peak = np.take_along_axis(correlation, best[..., None], -1)[..., 0]
        left = np.take_along_axis(correlation, ((best - 1) % columns)[..., None], -1)[..., 0]
        right = np.take_along_axis(correlation, ((best + 1) % columns)[..., None], -1)[..., 0]
        shift = best + _peak_offset(left, peak, right)
        shifts[start:stop] = (shift + columns / 2) % columns - columns / 2
        squared = query_sq[start:stop, None] + reference_sq[None, :] - 2.0 * peak
        distances[start:stop] = np.sqrt(np.maximum(squared, 0.0))
    return distances, shifts


def shift_to_yaw(shift: np.ndarray, columns: int) -> np.ndarray:
    """Radians of a longitude shift of ``shift`` columns on an N = ``columns`` grid."""
    return np.asarray(shift, dtype=np.float64) * (2 * np.pi / columns)


def circular_mean(angles: np.ndarray, weights: np.ndarray | None = None, *, axis: int = -1) -> np.ndarray:
    """Weighted circular mean of radians along ``axis``, in [-pi, pi)."""
    angles = np.asarray(angles, dtype=np.float64)
    weights = np.ones_like(angles) if weights is None else np.broadcast_to(weights, angles.shape)
    return wrap_angle(np.arctan2((weights * np.sin(angles)).sum(axis), (weights * np.cos(angles)).sum(axis)))


def estimate_yaw(
    query: np.ndarray,
    reference: np.ndarray,
    reference_yaw: np.ndarray,
    *,
    columns: int,
    neighbours: int = 1,
    candidates: np.ndarray | None = None,
) -> np.ndarray:
    """Each query frame's yaw from reference frames of known yaw, by longitude alignment.

    The ``neighbours`` reference frames nearest after alignment (among ``candidates`` if given,
    e.g. the frames an embedding retrieved by descriptor) each propose their yaw plus the
    aligning shift; the proposals are averaged on the circle, weighted by inverse distance.

    Args:
        query: (M, R, N // 2 + 1) complex, ``longitude_spectra`` of the frames to estimate.
        reference: (T, R, N // 2 + 1) complex, ``longitude_spectra`` of the training frames (or,
            without ``candidates``, their :class:`AlignmentReference`).
        reference_yaw: (T,) radians, the training frames' root yaw (``yaw_of`` their root rotation).
        columns: N, the histograms' longitude columns.
        neighbours: proposals per query, 1 <= neighbours <= T (or <= the candidates per query).
        candidates: optional (M, K) int indices into ``reference``: restrict the search to them.

    Returns:
        (M,) radians in [-pi, pi).
    """
    reference_yaw = np.asarray(reference_yaw, dtype=np.float64)
    if candidates is not None and isinstance(reference, AlignmentReference):
        raise ValueError("a candidate search aligns with subsets of the reference: pass its spectra, not an AlignmentReference")
    if reference_yaw.shape != (len(reference),):
        raise ValueError(f"expected reference_yaw of shape ({len(reference)},), got {reference_yaw.shape}")
    if candidates is None:
        distances, shifts = aligned_distances(query, reference, columns=columns)
        index = np.broadcast_to(np.arange(len(reference)), distances.shape)
    else:
        candidates = np.asarray(candidates, dtype=np.int64)
        if candidates.ndim != 2 or len(candidates) != len(query):
            raise ValueError(f"expected candidates of shape ({len(query)}, K), got {candidates.shape}")
        pairs = [aligned_distances(query[i : i + 1], reference[row], columns=columns) for i, row in enumerate(candidates)]
        distances = np.concatenate([d for d, _ in pairs])
        shifts = np.concatenate([s for _, s in pairs])
        index = candidates
    if not 1 <= neighbours <= distances.shape[1]:
        raise ValueError(f"neighbours must lie in [1, {distances.shape[1]}], got {neighbours}")
    order = np.argsort(distances, axis=1, kind="stable")[:, :neighbours]
    nearest = np.take_along_axis(index, order, 1)
    proposals = reference_yaw[nearest] + shift_to_yaw(np.take_along_axis(shifts, order, 1), columns)
    weights = 1.0 / np.maximum(np.take_along_axis(distances, order, 1), 1e-12)
    return circular_mean(proposals, weights, axis=1)
