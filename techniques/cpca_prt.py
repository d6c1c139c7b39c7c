"""cpca_prt: clustered principal component analysis of glossy transfer matrices (survey §7.4.4, Sloan,
Hall, Hart and Snyder [72], "Clustered principal components for precomputed radiance transfer"; the
transfer of ``prt_glossy``, §7.5.1 [71]).

The survey: "PCA was also used by Sloan et al. [72] to compress and speed up rendering. This technique
performs the PCA only on a local neighborhood to enable better compression (the local neighborhood
has very likely the same shading characteristics)." Each vertex's transfer matrix T_p (``prt_glossy``'s,
``[n^2, n^2, C]``, flattened to a vector x_p of D = C n^4 floats) is approximated in its cluster k(p)::

    x_p ~ m_k + sum_{i < N} w_pi b_ki,      w_pi = b_ki . (x_p - m_k),

m_k the cluster's mean, b_ki its first N = ``terms`` principal directions (orthonormal). So the
transferred radiance is ``T_p L ~ (M_k L) + sum_i w_pi (B_ki L)``: per frame the lighting goes through
each cluster's mean and basis matrices once (K (N + 1) matrix-vector products of n^2 x n^2), and a
vertex costs N multiply-adds of n^2-vectors instead of an n^2 x n^2 product: [72]'s speed-up. The rest
(interpolation, rotation into the pixel's tangent frame, Eq. 51's BRDF integration) is ``prt_glossy``'s
(:mod:`techniques._prtglossy`).

The clustering (:func:`cpca`), as [72] describes it:

* seeded by splitting (LBG): start with one cluster; in each round split every cluster (the ones of
  largest total error first, until ``clusters`` is reached) through its mean along its principal
  direction: the points with ``(x - m) . u > 0`` form the new cluster;
* after each round, ``iterations`` Lloyd iterations: every point goes to the cluster that
  *reconstructs it best*, ``argmin_k ||x - m_k||^2 - ||B_k (x - m_k)||^2`` (its error with the
  cluster's N-term PCA, not its distance to the mean), then each cluster's mean and PCA are recomputed
  from its points; this never increases the total squared error, and stops early when no point moves;
* a cluster left empty is refilled by re-splitting the cluster of largest total error (its points with
  ``(x - m) . u > 0`` move to it); a cluster that cannot be split (one point, or all equal) is not.
  With fewer splittable points than ``clusters`` the surplus clusters stay empty (zero mean and basis).

The clustering runs, exactly, in the span of the points (:func:`row_space`): the shadowed matrices
``T_ij = integral Y_i Y_j V`` see V only through its first 2n - 1 bands, so they span at most
(2n - 1)^2 of the n^4 dimensions (81 of 625 at 5 bands); cluster PCAs of at most 256 points or
dimensions are exact eigendecompositions, larger ones randomised subspace iterations (to ~1e-10).

Per frame (``shade``): the lighting through every cluster's mean and basis, ``[K, N + 1, n^2, 3]``,
then the per-vertex sums as one sparse product (a row per vertex holding ``1, w_p1 .. w_pN`` at its
cluster's N + 1 columns), then ``prt_glossy``'s per-pixel steps.

Deterministic: no random choice (the transfer's rays are seeded by ``seed``; the subspace iteration's
start has a fixed seed); principal directions have their sign fixed (largest component positive).

Storage (floats): per vertex N weights and a cluster index; per cluster (N + 1) D; against
``prt_glossy``'s D per vertex (D = n^4 = 625 at 5 bands, shadowed; 3 n^4 interreflected). With
``clusters`` = 1 this is plain PCA over the whole mesh; at ``terms`` = the rank (or one vertex per
cluster) it is exact. The script ``scripts/repro_cpca_prt.py`` measures [72]'s claims: on a 6418-vertex
scene CPCA's per-vertex step is several times faster than prt_glossy's and than plain PCA's at equal
error, while at equal *storage* plain PCA is as good or better there (K (N + 1) D per-cluster floats
outweigh V (N + 1) unless V / K is much larger than D, as on [72]'s meshes).

Figure 11: as ``prt_glossy`` (arbitrary isotropic and anisotropic, shift-variant through linear
textured parameters, self-shadowing, interreflections, dynamic lighting).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import torch

from shadelab.schema import Integer

from . import _prtglossy as PG
from . import _shbrdf as SB
from ._transfer import TransferParams
from .registry import param, register

__all__ = [
    "CPCAPRT",
    "Params",
    "cluster_errors",
    "compress",
    "cpca",
    "fit_clusters",
    "pca_basis",
    "reconstruct",
    "row_space",
    "storage_floats",
]

F64 = torch.float64
_CHUNK = 4096
_TINY = 1e-12
#: Clusters whose point count and dimension both exceed this get their PCA by subspace iteration.
_EXACT_UP_TO = 256


@dataclass(frozen=True)
class Params(TransferParams):
    clusters: int = param(256, Integer(ge=1, le=65536), "K clusters ([72]: 256)")
    terms: int = param(8, Integer(ge=0, le=16), "N PCA vectors per cluster ([72]: 0 to 16)")
    iterations: int = param(4, Integer(ge=0, le=100), "Lloyd iterations after each splitting round")
    bands: int = param(5, Integer(ge=2, le=8), "SH bands n of the transfer, the lighting and the BRDF (n^2 coefficients)")
    resolution: int = param(16, Integer(ge=2, le=128), "R texels per side of the parabolic view table of c(v)")


# ------------------------------------------------------------------------------------ CPCA

def _subspace_iteration(Z: torch.Tensor, terms: int, extra: int = 8, steps: int = 6):
    """Approximate top ``terms`` eigenpairs of ``Z^T Z`` (``Z`` ``[n, D]``) by randomised subspace iteration
    (Halko, Martinsson and Tropp 2011, Alg. 4.4) from a fixed-seed start (deterministic), with a
    Rayleigh-Ritz step: (values ``[terms + extra]``, vectors ``[terms + extra, D]``) by decreasing value."""
    p = min(terms + extra, min(Z.shape))
    g = torch.Generator().manual_seed(20030727)
    y = Z @ torch.randn(Z.shape[1], p, generator=g, dtype=F64)                   # [n, p]
    for _ in range(steps):
        y = Z @ (Z.T @ torch.linalg.qr(y)[0])
    q = torch.linalg.qr(Z.T @ torch.linalg.qr(y)[0])[0]                           # [D, p]: range of Z^T
    b = Z @ q
    evals, evecs = torch.linalg.eigh(b.T @ b)
    return evals.flip(0).clamp_min(0.0), (q @ evecs.flip(1)).T


def pca_basis(Z: torch.Tensor, terms: int) -> torch.Tensor:
    """The first ``terms`` principal directions of centred points ``Z`` ``[n, D]``: ``[terms, D]``
    orthonormal rows by decreasing variance (rows past the rank of Z are zero), each with its
    largest-magnitude component positive. Exact (the eigenvectors of Z^T Z, or of the smaller Gram
    matrix Z Z^T mapped through Z^T when n < D) when n or D is at most 256 or ``terms`` reaches the
    rank; else by randomised subspace iteration (six steps, converged to ~1e-10 on transfer data)."""
    n, dim = Z.shape
    out = torch.zeros(terms, dim, dtype=F64)
    if terms == 0 or n == 0:
        return out
    if terms < min(n, dim) and min(n, dim) > _EXACT_UP_TO:
        vals, vecs = _subspace_iteration(Z, terms)
    elif n < dim:                                      # the n x n Gram matrix: Z^T u / sqrt(lambda)
        evals, evecs = torch.linalg.eigh(Z @ Z.T)
        vals = evals.flip(0).clamp_min(0.0)
        vecs = (Z.T @ evecs.flip(1)).T / vals.sqrt().clamp_min(1e-300)[:, None]
    else:
        evals, evecs = torch.linalg.eigh(Z.T @ Z)
        vals, vecs = evals.flip(0), evecs.T.flip(0)
    r = min(terms, vecs.shape[0])
    vals, vecs = vals[:r], vecs[:r]
    keep = vals > _TINY * max(float(vals.max()) if r else 0.0, 1e-300)
    vecs = vecs * keep[:, None].to(F64)
    sign = torch.sign(vecs.gather(1, vecs.abs().argmax(1, keepdim=True)))
    out[:r] = vecs * torch.where(sign == 0, torch.ones_like(sign), sign)
    return out


def row_space(X: torch.Tensor) -> torch.Tensor:
    """An orthonormal basis ``[r, D]`` of the span of the rows of ``X`` ``[V, D]`` (the eigenvectors of
    the smaller Gram matrix whose eigenvalues exceed 1e-14 of the largest): every cluster mean and
    principal direction lies in it, so CPCA in the r coordinates ``X Q^T`` is CPCA of X, exactly. The
    shadowed transfer matrices have r <= (2n - 1)^2 (81 of 625 at 5 bands: ``T_ij = integral Y_i Y_j V``
    sees V only through its projection on 2n - 1 bands)."""
    V, dim = X.shape
    if V >= dim:
        vals, vecs = torch.linalg.eigh(X.T @ X)
        keep = vals > 1e-14 * max(float(vals.max()), 1e-300)
        return vecs[:, keep].T.flip(0).contiguous()
    vals, vecs = torch.linalg.eigh(X @ X.T)
    keep = vals > 1e-14 * max(float(vals.max()), 1e-300)
    q = (X.T @ vecs[:, keep]) / vals[keep].sqrt()                                   # [D, r]
    return q.T.flip(0).contiguous()


def fit_clusters(X: torch.Tensor, labels: torch.Tensor, count: int, terms: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Each cluster's mean ``[count, D]`` and PCA basis ``[count, terms, D]`` from its points ``X``
    ``[V, D]`` with ``labels`` ``[V]`` (an empty cluster gets zeros)."""
    dim = X.shape[1]
    means = torch.zeros(count, dim, dtype=F64)
    bases = torch.zeros(count, terms, dim, dtype=F64)
    for k in range(count):
        pts = X[labels == k]
        if pts.shape[0] == 0:
            continue
        means[k] = pts.mean(0)
        bases[k] = pca_basis(pts - means[k], terms)
    return means, bases


def cluster_errors(X: torch.Tensor, means: torch.Tensor, bases: torch.Tensor, mode: str = "error") -> torch.Tensor:
    """``[V, K]``: each point's squared reconstruction error with each cluster's mean and PCA,
    ``||x - m_k||^2 - ||B_k (x - m_k)||^2`` (``mode="error"``), or its squared distance to the mean
    ``||x - m_k||^2`` (``mode="distance"``, the classic k-means rule, for comparison)."""
    K, N = bases.shape[:2]
    mm = (means * means).sum(1)                                                     # [K]
    flat = bases.reshape(K * N, X.shape[1])
    bm = torch.einsum("knd,kd->kn", bases, means)                                   # [K, N]
    out = torch.empty(X.shape[0], K, dtype=F64)
    for lo in range(0, X.shape[0], _CHUNK):
        x = X[lo:lo + _CHUNK]
        d2 = (x * x).sum(1, keepdim=True) - 2.0 * x @ means.T + mm[None]            # [c, K]
        if mode == "error" and N:
            proj = (x @ flat.T).reshape(-1, K, N) - bm[None]                        # [c, K, N]
            d2 = d2 - (proj * proj).sum(-1)
        out[lo:lo + _CHUNK] = d2
    return out.clamp_min(0.0)


def _own_errors(X, labels, means, bases) -> torch.Tensor:
    """``[V]``: each point's reconstruction error in its own cluster."""
    out = torch.empty(X.shape[0], dtype=F64)
    for k in torch.unique(labels).tolist():
        sel = labels == k
        z = X[sel] - means[k]
        w = z @ bases[k].T
        out[sel] = ((z * z).sum(1) - (w * w).sum(1)).clamp_min(0.0)
    return out


def _principal_direction(z: torch.Tensor, steps: int = 24) -> torch.Tensor:
    """The direction of largest variance of centred points ``z`` ``[n, D]`` by power iteration from the
    point farthest from the mean (deterministic; a few dozen matrix-vector products, no LAPACK call;
    a split needs a good direction, not an exact one): ``[D]`` unit, or zeros when all points coincide."""
    u = z[(z * z).sum(1).argmax()]
    for _ in range(steps):
        u = z.T @ (z @ u)
        u = u / u.norm().clamp_min(1e-300)
    return u


def _split(X: torch.Tensor, labels: torch.Tensor, k: int, new: int) -> bool:
    """Move the points of cluster ``k`` on the positive side of its principal direction (through its
    mean) to cluster ``new``, in place. False (nothing moved) when the cluster cannot be split."""
    idx = torch.nonzero(labels == k)[:, 0]
    if idx.numel() < 2:
        return False
    z = X[idx] - X[idx].mean(0)
    u = _principal_direction(z)
    side = z @ u > 0
    if not bool(side.any()) or bool(side.all()):
        return False
    labels[idx[side]] = new
    return True


def _fill_empty(X, labels, count, means, bases) -> bool:
    """Refill each empty cluster among ``0 .. count - 1`` by re-splitting the cluster of largest total
    error (``labels`` in place; the two clusters' models refitted in ``means`` and ``bases`` after each
    split, so that the next empty one sees the new errors). True if a cluster was refilled."""
    sizes = torch.bincount(labels, minlength=count)
    empty = torch.nonzero(sizes == 0)[:, 0].tolist()
    if not empty:
        return False
    terms = bases.shape[1]
    err = _own_errors(X, labels, means, bases)
    totals = torch.zeros(count, dtype=F64).index_add_(0, labels, err)
    unsplittable: set[int] = set()
    changed = False
    for e in empty:
        filled = False
        for k in torch.argsort(totals, descending=True, stable=True).tolist():
            if totals[k] <= 0:
                break
            if k in unsplittable:
                continue
            if not _split(X, labels, k, e):
                unsplittable.add(k)
                continue
            for j in (k, e):                                 # refit the two halves and their totals
                sel = labels == j
                means[j] = X[sel].mean(0)
                z = X[sel] - means[j]
                bases[j] = pca_basis(z, terms)
                w = z @ bases[j].T
                totals[j] = ((z * z).sum(1) - (w * w).sum(1)).clamp_min(0.0).sum()
            filled = changed = True
            break
        if not filled:                                       # nothing left to split: the rest stay empty
            break
    return changed


def cpca(X: torch.Tensor, clusters: int, terms: int, iterations: int = 4, assign: str = "error",
         init: torch.Tensor | None = None) -> dict:
    """Clustered PCA of the rows of ``X`` ``[V, D]`` (float64; module docstring).

    Args:
        clusters: K, the clusters wanted (fewer are filled when fewer points can be told apart).
        terms: N principal directions per cluster.
        iterations: Lloyd iterations after each splitting round (and after ``init``).
        assign: ``"error"`` (by reconstruction error, [72]) or ``"distance"`` (to the mean, k-means'
            rule; for comparison only).
        init: ``[V]`` starting labels in ``0 .. clusters - 1`` instead of the splitting (empty
            clusters allowed: they are refilled); then only the Lloyd iterations run.

    Returns:
        ``{"labels": [V] int64, "means": [K, D], "bases": [K, N, D], "weights": [V, N], "error": total
        squared reconstruction error (float), "clusters_used": non-empty clusters (int), "rank": the
        dimension r of the rows' span, in which the clustering runs (:func:`row_space`)}``.
    """
    X = X.to(F64)
    V = X.shape[0]
    Q = row_space(X)                                                                  # [r, D]
    X_full, X = X, X @ Q.T                                                            # CPCA in r coordinates

    def lloyd(labels, count):
        for _ in range(int(iterations)):
            means, bases = fit_clusters(X, labels, count, terms)
            new = cluster_errors(X, means, bases, assign).argmin(1)
            means, bases = fit_clusters(X, new, count, terms) if _fill_empty(X, new, count, means, bases) \
                else (means, bases)
            if torch.equal(new, labels):
                break
            labels = new
        return labels

    if init is not None:
        labels = init.to(torch.int64).clone()
        count = int(clusters)
        means, bases = fit_clusters(X, labels, count, terms)
        _fill_empty(X, labels, count, means, bases)
        labels = lloyd(labels, count)
    else:
        labels = torch.zeros(V, dtype=torch.int64)
        count = 1
        while count < clusters:
            means, bases = fit_clusters(X, labels, count, terms)
            err = _own_errors(X, labels, means, bases)
            totals = torch.zeros(count, dtype=F64).index_add_(0, labels, err)
            split = 0
            for k in torch.argsort(totals, descending=True, stable=True).tolist():
                if count + split >= clusters or totals[k] <= 0:
                    break
                split += _split(X, labels, k, count + split)
            if not split:
                break
            count += split
            labels = lloyd(labels, count)
    means, bases = fit_clusters(X, labels, int(clusters), terms)
    weights = torch.zeros(V, int(terms), dtype=F64)
    for k in torch.unique(labels).tolist():
        sel = labels == k
        weights[sel] = (X[sel] - means[k]) @ bases[k].T
    means, bases = means @ Q, bases @ Q                                               # back to D coordinates
    err = _own_errors(X_full, labels, means, bases)
    return {"labels": labels, "means": means, "bases": bases, "weights": weights, "error": float(err.sum()),
            "clusters_used": int(torch.unique(labels).numel()), "rank": int(Q.shape[0])}


def reconstruct(model: dict) -> torch.Tensor:
    """``[V, D]``: every point's approximation ``m_k + sum_i w_i b_ki`` in its cluster."""
    lab = model["labels"]
    out = model["means"][lab].clone()
    for k in torch.unique(lab).tolist():
        sel = lab == k
        out[sel] += model["weights"][sel] @ model["bases"][k]
    return out


def storage_floats(vertices: int, dim: int, clusters: int, terms: int) -> dict:
    """Floats stored: ``{"per_vertex": N + 1 (weights and the cluster index), "per_cluster": (N + 1) D,
    "total": V (N + 1) + K (N + 1) D}``."""
    return {"per_vertex": terms + 1, "per_cluster": (terms + 1) * dim,
            "total": vertices * (terms + 1) + clusters * (terms + 1) * dim}


def compress(T: torch.Tensor, vertices: int, clusters: int, terms: int, iterations: int = 4) -> dict:
    """The CPCA part of the state from transfer matrices ``T`` ``[V, n^2, n^2, C]`` (or ``[1, ...]``, the
    same at every one of ``vertices``): ``{"labels", "weights", "means", "bases", "channels": C,
    "error"}`` (:func:`cpca` of the flattened matrices)."""
    X = T.expand(vertices, *T.shape[1:]).reshape(vertices, -1)
    model = cpca(X, clusters, terms, iterations)
    return {"labels": model["labels"], "weights": model["weights"], "means": model["means"],
            "bases": model["bases"], "channels": int(T.shape[-1]), "error": model["error"]}


# ------------------------------------------------------------------------------- technique

@register("cpca_prt")
class CPCAPRT(PG.GlossyTransfer):
    """prt_glossy's transfer matrices compressed by clustered PCA (LBG splitting, assignment by reconstruction
    error); per frame the lighting through each cluster's mean and basis, per vertex a weighted sum of the terms"""
    survey = "§7.4.4 [72] (and §7.5.1 [71], Eq. 51)"
    Params = Params
    knob = "clusters"
    probes = ("prt_glossy_torus_ground_studio", "prt_ward_torus_ground_studio")
    unsupported = ("lambert_sphere_studio_point", "blinn_phong_teapot", "mirror_sphere_sky")
    # (the first setting is the one the dynamic-scene checks use)
    extremes = ({"clusters": 8, "terms": 2, "rays": 16, "bands": 3, "resolution": 4},
                {"clusters": 1, "terms": 0, "rays": 8, "bands": 3, "resolution": 2},
                {"clusters": 64, "terms": 16, "rays": 4, "bands": 2, "resolution": 2, "iterations": 1},
                {"transfer": "unshadowed", "clusters": 4, "terms": 2, "bands": 3, "resolution": 2},
                {"transfer": "interreflected", "clusters": 8, "terms": 4, "rays": 4, "bands": 3, "resolution": 2})
    invalid = ({"clusters": 0}, {"terms": 17}, {"bands": 1}, {"transfer": "ambient"},
               {"transfer": "shadowed", "bounces": 2})

    def precompute(self, scene) -> dict:
        """``{"labels": [V] int64, "weights": [V, N], "means": [K, D], "bases": [K, N, D] (float64, D =
        C n^4 of the flattened world-frame transfer matrices), "channels": C, "error", "bands",
        "resolution", view tables}``."""
        p = self.params
        T = PG.transfer_matrices(scene, p.bands, p.rays, p.transfer, p.bounces, p.seed, desc="cpca_prt rays")
        return {**compress(T, PG.vertex_count(scene), p.clusters, p.terms, p.iterations),
                "bands": p.bands, "resolution": p.resolution, **SB.view_tables(scene, p.bands, p.resolution)}

    def vertex_radiance(self, scene, state: dict) -> torch.Tensor:
        """``[V, n^2, 3]`` float64: ``(M_k L) + sum_i w_pi (B_ki L)`` per vertex. The lighting goes through
        each cluster's mean and basis once (``[K, N + 1, n^2, 3]``); the per-vertex sums are one sparse
        product, a row per vertex holding ``(1, w_p1, ..., w_pN)`` at its cluster's columns."""
        k2 = int(state["bands"]) ** 2
        c = int(state["channels"])
        means, bases, light, lab = state["means"], state["bases"], state["L"], state["labels"]
        K, N = bases.shape[:2]
        V = lab.shape[0]
        ml = PG.transferred_radiance(means.reshape(K, k2, k2, c), light, K)                  # [K, n^2, 3]
        if N:
            bl = PG.transferred_radiance(bases.reshape(K * N, k2, k2, c), light, K * N).reshape(K, N, k2, 3)
            atoms = torch.cat([ml[:, None], bl], dim=1)                                          # [K, N + 1, n^2, 3]
        else:
            atoms = ml[:, None]
        w = torch.cat([torch.ones(V, 1, dtype=F64), state["weights"].to(F64)], dim=1)             # [V, N + 1]
        cols = (lab[:, None] * (N + 1) + torch.arange(N + 1)).reshape(-1)
        rows = torch.arange(0, V * (N + 1) + 1, N + 1)
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Sparse CSR tensor support is in beta")
            W = torch.sparse_csr_tensor(rows, cols, w.reshape(-1), size=(V, K * (N + 1)), check_invariants=False)
            return (W @ atoms.reshape(K * (N + 1), k2 * 3)).reshape(V, k2, 3)
