"""Point sampling for set abstraction: farthest-point sampling and ball-query grouping.

Both work on batches of clouds in plain torch, (B, N, 3) points in [m], and are
deterministic: farthest-point sampling starts from a given index (0 by default, or one
drawn from a seeded ``torch.Generator``) and ball query takes neighbours in index order.
"""

from __future__ import annotations

import torch


def farthest_point_sample(
    points: torch.Tensor, m: int, generator: torch.Generator | None = None
) -> torch.Tensor:
    """Pick ``m`` indices per cloud by iterative farthest-point sampling.

    The first index is 0, or uniform from ``generator`` if one is given; each next one is
    the point farthest (Euclidean) from those picked so far, the lowest index on ties.

    Args:
        points: (B, N, 3) point clouds in [m].
        m: number of points to pick, in [1, N].
        generator: seeded generator for the start index; None starts at index 0.

    Returns:
        (B, m) int64 indices into the N points; distinct whenever the cloud holds at
        least ``m`` distinct points.

    Raises:
        ValueError: if ``points`` is not (B, N, 3) or ``m`` is out of range.
    """
    if points.dim() != 3 or points.shape[-1] != 3:
        raise ValueError(f"points must have shape (B, N, 3); got {tuple(points.shape)}")
    b, n, _ = points.shape
    if isinstance(m, bool) or not isinstance(m, int) or not 1 <= m <= n:
        raise ValueError(f"m must be an integer in [1, {n}]; got {m!r}")
    idx = torch.empty(b, m, dtype=torch.long, device=points.device)
    if generator is None:
        current = torch.zeros(b, dtype=torch.long, device=points.device)
    else:
        current = torch.randint(n, (b,), generator=generator).to(points.device)
    nearest = torch.full((b, n), float("inf"), dtype=points.dtype, device=points.device)
    rows = torch.arange(b, device=points.device)
    for k in range(m):
        idx[:, k] = current
        d = (points - points[rows, current][:, None, :]).square().sum(-1)
        nearest = torch.minimum(nearest, d)
        current = nearest.argmax(dim=1)
    return idx


def ball_query(
    points: torch.Tensor, centroids: torch.Tensor, radius: float, k: int
) -> torch.Tensor:
    """Group, for each centroid, up to ``k`` points within ``radius`` of it.

    Neighbours are taken in index order; a group with fewer than ``k`` of them is padded
    with its first neighbour, and a centroid with none gets its nearest point (as in
    PointNet++), so every returned index lies within ``radius`` unless that fallback.

    Args:
        points: (B, N, 3) point clouds in [m].
        centroids: (B, M, 3) group centres in [m].
        radius: ball radius in [m], > 0.
        k: group size, in [1, N].

    Returns:
        (B, M, k) int64 indices into the N points.

    Raises:
        ValueError: on a shape mismatch, ``radius <= 0`` or ``k`` out of range.
    """
    if points.dim() != 3 or points.shape[-1] != 3:
        raise ValueError(f"points must have shape (B, N, 3); got {tuple(points.shape)}")
    if centroids.dim() != 3 or centroids.shape[-1] != 3 or centroids.shape[0] != points.shape[0]:
        raise ValueError(
            f"centroids must have shape ({points.shape[0]}, M, 3); got {tuple(centroids.shape)}"
        )
    if not radius > 0.0:
        raise ValueError(f"radius must be > 0 [m]; got {radius}")
    n = points.shape[1]
    if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= n:
        raise ValueError(f"k must be an integer in [1, {n}]; got {k!r}")
    d2 = squared_distances(centroids, points)
    order = torch.arange(n, device=points.device).expand_as(d2)
    # Out-of-ball points get index n, so sorting puts in-ball ones first, in index order.
    keyed = torch.where(d2 <= radius * radius, order, torch.full_like(order, n))
    group = keyed.topk(k, dim=-1, largest=False, sorted=True).values
    first = group[..., :1]
    first = torch.where(first == n, d2.argmin(dim=-1, keepdim=True), first)
    return torch.where(group == n, first.expand_as(group), group)


def squared_distances(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Squared distances (B, M, N) in [m^2] between (B, M, 3) and (B, N, 3) points.

    ``|a|^2 + |b|^2 - 2 a.b`` (one batched matmul; exact to rounding), clamped at 0.
    """
    sq = a.square().sum(-1)[:, :, None] + b.square().sum(-1)[:, None, :]
    return (sq - 2.0 * torch.bmm(a, b.transpose(1, 2))).clamp_min_(0.0)


def gather_points(values: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """Gather rows of ``values`` (B, N, C) by indices ``idx`` (B, ...) -> (B, ..., C)."""
    b = values.shape[0]
    flat = idx.reshape(b, -1)
    out = torch.gather(values, 1, flat[..., None].expand(-1, -1, values.shape[-1]))
    return out.reshape(*idx.shape, values.shape[-1])
