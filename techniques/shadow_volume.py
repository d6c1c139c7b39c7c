"""shadow_volume: Crow's shadow volumes, depth-pass counting per pixel (survey §6.4.1, [14]).

Survey §6.4.1: "Shadow volumes create a volume (using a polygonal representation) around the blocker
geometry, which tells you that everything inside this volume is in shadow. Rendering with shadow volumes
can be done quickly by counting how many front- and backfacing polygons defining the shadow volume there
are between the point to be drawn and the eye point." Crow [14] builds the polygons from the
occluders' silhouette edges seen from the light, extruded away from it; the count between the eye and
the point is the stencil buffer's depth pass.

Volumes, for meshes that are not closed 2-manifolds (the Newell teapot's patches, a ground plane):
every triangle T of every object, oriented so that it faces the light (its corners reordered when its
winding faces away; triangles edge-on to the light are dropped: their volume is empty), bounds its own
volume V_T = {X : the segment from X to the light crosses T}, closed by T (the near cap) and by the three
quads extruded from its edges away from the light. A point is in shadow iff it lies in some V_T, so the
shadow is well defined for any triangle soup and equals the reference's shadow-ray visibility. The count
of volumes containing X, sum_T [X in V_T], changes by +-1 across each side quad; where two triangles
share an edge (welded by position across UV seams) their quads coincide, so their signed multiplicities
are summed per edge and the edges whose sum is 0 (interior edges, where the two quads cancel) are
dropped. What remains are the silhouette edges of the light-facing set (for a closed mesh: the
contour edges between front- and back-facing triangles, with multiplicity 2 because the back half,
re-oriented, casts its own nested volume) and the open boundaries (the plane's rim, the teapot's lid
gap): exactly Crow's silhouette volumes, generalised. The precompute stores the edges and their
extrusion directions; the shade extrudes them just past the bounding box of the scene and the eyes
(1.1 times its diagonal), so no segment from an eye to a point reaches a far cap, and the quads' far
corners stay of the scene's size.

Shade, per light and camera: the stencil buffer's depth pass, computed exactly. Each pixel's primary ray
(from the eye to just before the pixel's surface point) counts the volume quads it crosses, and the
count starts at the number of volumes that contain the eye (Carmack's problem: the eye inside a volume;
computed per camera as the number of triangles the segment from the eye to the light crosses, float64).
Each crossing adds the quad's multiplicity times +1 when the quad faces the eye (entering) and -1
otherwise (leaving). The pixel is lit iff the final count is 0. No near cap is crossed between the eye
and a visible point (the caps are the scene's own triangles), so depth pass is exact here.

The crossings are rasterised rather than cast (:func:`count_depth_pass`). All rays of a camera share its
eye, so what a quad's test needs from the eye is computed once per quad (:func:`quad_planes`: the four
planes through the eye and its edges, and its own plane); a ray crosses the quad iff its screen point
lies on the inner side of the four edge planes and the plane lies nearer than the ray's stop: float64,
four and one dot products. The quads meet the pixels through a quadtree of screen tiles (4 x 4 pixels
and up), each tile bounded by the box of its rays' screen points and the range of their stopping
depths: a tile/quad pair is dropped when the quad's screen box misses the tile's, the tile lies outside
one of the quad's edge planes, or the quad lies beyond every stop in the tile; it counts for the whole
tile when the tile lies inside the quad's cone and the plane nearer than every stop (with a 1e-9
margin); else it passes to the four children, and at 4 x 4 every ray of the tile takes the exact test. So
a quad costs about the pixels along its outline, not the image. No knob: the shadows are exact and hard;
the only errors are float64 ties, a ray through the line two quads share (counted for both).

The visibility (0 or 1) multiplies each light's exact direct term (:func:`techniques.common.direct_delta`).
:func:`count_bruteforce` is an independent all-pairs oracle (torch, float64) for the tests.
"""

from __future__ import annotations

import math

import torch

from shadelab.lighting.lights import PointLight

from ._shadow import (F64, ShadowTechnique, light_kind, ray_triangle_hits, scene_extent, segment_hits,
                      world_triangles)
from .common import delta_lights, direct_delta
from .registry import register

STOP = 1e-5              # the ray stops this far (scene diagonals) before the pixel's surface point
TILE = 4                 # the finest tiles: TILE x TILE pixels (a power of two)
TOP = 64                 # the coarsest tiles, at most this many per camera, meet every quad
MARGIN = 1e-9            # the tiles' screen boxes widened by this (relative): every ray strictly inside
DEPTH = 1e-9             # relative depth margin of a whole-tile decision; closer calls go to the pixels
WIDE = 0.05              # rays this far off the camera's mean direction (cosine) meet every quad
PAIRS = 1 << 18          # ray/quad tests per batch at the pixels


def _weld(tri: torch.Tensor, extent: float) -> torch.Tensor:
    """Vertex ids ``[F, 3]`` shared by corners at the same position (to 1e-9 of the scene's size)."""
    corners = tri.reshape(-1, 3)
    q = torch.round(corners / (1e-9 * max(extent, 1e-12))).to(torch.int64)
    _, ids = torch.unique(q, dim=0, return_inverse=True)
    return ids.reshape(-1, 3)


def silhouette_quads(tri: torch.Tensor, light, extent: float) -> dict:
    """Volume quads of the triangles ``[F, 3, 3]`` (world, float64) for one light.

    Returns the edges ``a``, ``b`` ``[Q, 3]`` and their unit extrusion directions ``da``, ``db`` ``[Q, 3]``
    away from the light (:func:`extrude` makes the quads), ``normal`` ``[Q, 3]`` the outward normal of a volume whose light-facing triangle has the edge a -> b
    (counter-clockwise seen from the light), ``weight`` ``[Q]`` the summed signed multiplicity, and
    ``edges`` (= Q).
    """
    ids = _weld(tri, extent)
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    n = torch.linalg.cross(e1, e2)
    centroid = tri.mean(1)
    if isinstance(light, PointLight):
        towards = light.position.to(F64)[None] - centroid
    else:
        towards = (-light.direction.to(F64))[None].expand_as(centroid)
    s = (n * towards).sum(-1)
    scale = n.norm(dim=-1) * towards.norm(dim=-1)
    keep = s.abs() > 1e-12 * scale                                          # edge-on: empty volume
    tri, ids, s = tri[keep], ids[keep], s[keep]
    flip = s < 0                                                            # reorder to face the light
    tri = torch.where(flip[:, None, None], tri[:, [0, 2, 1]], tri)
    ids = torch.where(flip[:, None], ids[:, [0, 2, 1]], ids)
    a_id = ids.reshape(-1)
    b_id = ids[:, [1, 2, 0]].reshape(-1)
    a_p = tri.reshape(-1, 3)
    b_p = tri[:, [1, 2, 0]].reshape(-1, 3)
    lo, hi = torch.minimum(a_id, b_id), torch.maximum(a_id, b_id)
    sign = torch.where(a_id < b_id, 1, -1)
    keys, inv = torch.unique(torch.stack([lo, hi], 1), dim=0, return_inverse=True)
    net = torch.zeros(keys.shape[0], dtype=torch.int64).index_add_(0, inv, sign)
    # one representative corner pair per edge, in canonical order (lo -> hi)
    first = torch.full((keys.shape[0],), a_id.numel(), dtype=torch.int64).scatter_reduce_(
        0, inv, torch.arange(a_id.numel()), reduce="amin")
    pa, pb = a_p[first], b_p[first]
    swap = (a_id[first] > b_id[first])[:, None]
    pa, pb = torch.where(swap, pb, pa), torch.where(swap, pa, pb)
    live = net != 0
    pa, pb, net = pa[live], pb[live], net[live]
    if isinstance(light, PointLight):
        lp = light.position.to(F64)[None]
        da = (pa - lp) / (pa - lp).norm(dim=-1, keepdim=True).clamp_min(1e-300)
        db = (pb - lp) / (pb - lp).norm(dim=-1, keepdim=True).clamp_min(1e-300)
    else:
        da = db = light.direction.to(F64)[None].expand_as(pa)
    normal = torch.linalg.cross(da, pb - pa)                                 # outward for a -> b CCW from the light
    return {"a": pa, "b": pb, "da": da, "db": db, "normal": normal, "weight": net, "edges": int(net.numel())}


def extrude(entry: dict, length: float) -> torch.Tensor:
    """The volume quads ``[Q, 4, 3]`` (a, b, b + length db, a + length da) of one light's edges."""
    a, b, da, db = entry["a"], entry["b"], entry["da"], entry["db"]
    return torch.stack([a, b, b + length * db, a + length * da], dim=1)


def quad_planes(quads: torch.Tensor, normal: torch.Tensor, weight: torch.Tensor, eye: torch.Tensor,
                frame: torch.Tensor) -> dict:
    """What the crossing test of each volume quad ``[Q, 4, 3]`` (world, float64) needs from one eye ``[3]``
    and that does not depend on the pixel, in camera coordinates: ``frame`` ``[3, 3]`` holds the camera's
    unit right, up and forward vectors (world) as rows, and a ray ``d`` then has coordinates
    ``(s_x, s_y, 1) (d . forward)``, ``s`` its screen point.

    ``G`` ``[Q, 4, 3]``: the planes through the eye and the edges k -> k + 1, oriented inwards (a ray lies
    in the quad's cone iff ``G_k . (s, 1) >= 0`` for every k); ``N`` ``[Q, 3]``, ``C`` ``[Q]`` > 0: the quad's
    plane ``(X - eye) . N = C``, which a ray in the cone crosses at camera depth ``C / N . (s, 1)``;
    ``box`` ``[4, Q]``: the screen box (x0, x1, y0, y1) of the corners where all lie ahead of the eye
    (else unbounded); ``depth`` ``[Q]``: the corners' least camera depth; ``step`` ``[Q]`` int64: the quad's ``weight``
    (``normal`` ``[Q, 3]``, ``weight`` ``[Q]`` of :func:`silhouette_quads`) where it faces the eye (a ray
    enters the volume), minus it where not, and 0 where the eye lies in its plane (no ray crosses it).
    """
    rel = quads - eye                                                    # [Q, 4, 3]
    edges = torch.linalg.cross(rel, rel.roll(-1, dims=1))                # eye, corner k, corner k + 1
    winding = torch.linalg.cross(quads[:, 2] - quads[:, 0], quads[:, 3] - quads[:, 1])
    cw = (rel[:, 0] * winding).sum(-1)                                   # the eye's side of the plane
    face = (rel[:, 0] * normal).sum(-1)
    sgn = torch.sign(cw)
    step = torch.where(face < 0, weight, -weight)
    step = torch.where((cw != 0) & (face != 0), step, torch.zeros_like(step))
    ft = frame.T
    v = rel @ ft
    ahead = (v[..., 2] > 0).all(1)
    w = torch.where(ahead[:, None], v[..., 2], 1.0)
    px_, py_ = v[..., 0] / w, v[..., 1] / w
    inf = torch.full_like(cw, float("inf"))
    box = torch.stack([torch.where(ahead, px_.amin(1), -inf), torch.where(ahead, px_.amax(1), inf),
                       torch.where(ahead, py_.amin(1), -inf), torch.where(ahead, py_.amax(1), inf)])
    return {"G": (edges * sgn[:, None, None]) @ ft, "N": (winding * sgn[:, None]) @ ft, "C": cw.abs(),
            "box": box, "depth": v[..., 2].amin(1), "step": step}


def _halve(x: torch.Tensor, fill: float, op: str) -> torch.Tensor:
    """Tile grid ``[ty, tx]`` -> ``[ceil(ty / 2), ceil(tx / 2)]``: ``op`` (amin, amax) over 2 x 2 blocks."""
    ty, tx = x.shape
    if ty % 2 or tx % 2:
        x = torch.nn.functional.pad(x, (0, tx % 2, 0, ty % 2), value=fill)
    return getattr(x.reshape(x.shape[0] // 2, 2, x.shape[1] // 2, 2), op)(dim=(1, 3))


def _tile_grids(sx, sy, wp, rows, cols):
    """Per level (0: TILE x TILE cells, then doubling until at most TOP tiles per camera): ``(table, ty,
    tx)``, ``table`` ``[ty tx, 6]`` the bounds (x0, x1, y0, y1, w_lo, w_hi) over each tile's rays of
    their screen points (widened by MARGIN) and stopping depths (x0 = +inf where a tile has no ray); and
    the level-0 tile of every ray ``[n]``."""
    shift = TILE.bit_length() - 1
    ty, tx = (int(rows.max()) >> shift) + 1, (int(cols.max()) >> shift) + 1
    k0 = (rows >> shift) * tx + (cols >> shift)
    inf = float("inf")
    lo = torch.full((3, ty * tx), inf, dtype=F64)
    hi = torch.full((3, ty * tx), -inf, dtype=F64)
    for i, x in enumerate((sx, sy, wp)):
        lo[i].scatter_reduce_(0, k0, x, "amin")
        hi[i].scatter_reduce_(0, k0, x, "amax")
    lo, hi = lo.view(3, ty, tx), hi.view(3, ty, tx)
    grids = []
    while True:
        x0, x1 = lo[0] - MARGIN * (1 + lo[0].abs()), hi[0] + MARGIN * (1 + hi[0].abs())
        y0, y1 = lo[1] - MARGIN * (1 + lo[1].abs()), hi[1] + MARGIN * (1 + hi[1].abs())
        table = torch.stack([x0, x1, y0, y1, lo[2], hi[2]], -1).reshape(-1, 6)
        grids.append((table, lo.shape[1], lo.shape[2]))
        if lo.shape[1] * lo.shape[2] <= TOP:
            return grids, k0
        lo = torch.stack([_halve(x, inf, "amin") for x in lo])
        hi = torch.stack([_halve(x, -inf, "amax") for x in hi])


def _quad_table(pl: dict) -> torch.Tensor:
    """``[Q, 21]``: box (4), least depth, C, N (3), G (12) of :func:`quad_planes`, one row per quad."""
    return torch.cat([pl["box"].T, pl["depth"][:, None], pl["C"][:, None], pl["N"], pl["G"].reshape(-1, 12)], 1)


def _classify(qt: torch.Tensor, tiles: torch.Tensor, quads: torch.Tensor, table: torch.Tensor):
    """Tile/quad pairs (``tiles``, ``quads`` ``[P]``) at one level (tile ``table`` of :func:`_tile_grids`,
    quad table ``qt`` of :func:`_quad_table`): the pairs ``(tiles, quads)`` whose every ray crosses the
    quad before it stops (the tile inside the quad's cone and the plane nearer than the tile's nearest
    stop, by a margin), and the pairs still open. The others are out: the quad's screen box misses the
    tile's, the tile lies outside one of the quad's edge planes, or the quad lies wholly beyond the
    tile's farthest stop. A linear function's least and greatest values over the tile's box are its
    value at the centre -+ the radius ``|a| h_x + |c| h_y``."""
    t, q = table[tiles], qt[quads]                                       # [P, 6], [P, 21]
    keep = ((q[:, 1] >= t[:, 0]) & (q[:, 0] <= t[:, 1]) & (q[:, 3] >= t[:, 2]) & (q[:, 2] <= t[:, 3])
            & (q[:, 4] < t[:, 5])).nonzero().flatten()
    tiles, quads, t, q = tiles[keep], quads[keep], t[keep], q[keep]
    cx, cy = (0.5 * (t[:, 0] + t[:, 1]))[:, None], (0.5 * (t[:, 2] + t[:, 3]))[:, None]
    hx, hy = (0.5 * (t[:, 1] - t[:, 0]))[:, None], (0.5 * (t[:, 3] - t[:, 2]))[:, None]
    a, c, w = q[:, 6::3], q[:, 7::3], q[:, 8::3]                          # [P, 5]: N, then the 4 edges
    mid = a * cx + c * cy + w
    rad = a.abs() * hx + c.abs() * hy
    lo_, hi_ = mid - rad, mid + rad
    out = (hi_[:, 1:] < 0).any(1)
    full = (lo_[:, 1:] > 0).all(1) & ~out & (lo_[:, 0] > 0)
    cq = q[:, 5]
    all_in = full & (cq < t[:, 4] * (1 - DEPTH) * lo_[:, 0])            # nearest crossing before every stop
    none = full & (cq > t[:, 5] * (1 + DEPTH) * hi_[:, 0])              # farthest beyond every stop
    rest = ~(out | none | all_in)
    return tiles[all_in], quads[all_in], tiles[rest], quads[rest]


def _count_camera(pl: dict, sx, sy, wp, rows, cols) -> torch.Tensor:
    """The signed crossings ``[n]`` int64 of one camera's rays with the quads of ``pl``
    (:func:`quad_planes`): rays by screen point ``sx``, ``sy`` and stopping depth ``wp`` (camera frame)
    ``[n]``, in grid cells ``rows``, ``cols`` ``[n]`` int64, one ray per cell (pixels).

    A quadtree over the cells: the coarsest tiles meet every quad; a pair either is decided for the
    whole tile (:func:`_classify`) or passes to the tile's four children; pairs still open at TILE x TILE
    test each ray of the tile against the quad (the exact test of :func:`quad_planes`)."""
    n = sx.numel()
    grids, k0 = _tile_grids(sx, sy, wp, rows, cols)
    qt = _quad_table(pl)
    acc = [torch.zeros(g[0].shape[0], dtype=torch.int64) for g in grids]
    step = pl["step"]
    live = (step != 0).nonzero().flatten()
    present = (grids[-1][0][:, 0] < float("inf")).nonzero().flatten()
    tiles, quads = present.repeat_interleave(live.numel()), live.repeat(present.numel())
    dy, dx = torch.tensor([0, 0, 1, 1]), torch.tensor([0, 1, 0, 1])
    for level in range(len(grids) - 1, -1, -1):
        table, ny, nx = grids[level]
        if level < len(grids) - 1:                          # the four children of each open pair
            px_ = grids[level + 1][2]
            cy, cx = (2 * (tiles // px_))[:, None] + dy, (2 * (tiles % px_))[:, None] + dx
            ok = (cy < ny) & (cx < nx)
            tiles, quads = (cy * nx + cx)[ok], quads[:, None].expand(-1, 4)[ok]
            have = (table[:, 0] < float("inf"))[tiles]
            tiles, quads = tiles[have], quads[have]
        if tiles.numel() == 0:
            break
        t_in, q_in, tiles, quads = _classify(qt, tiles, quads, table)
        acc[level].index_add_(0, t_in, step[q_in])
    for level in range(len(grids) - 1, 0, -1):             # whole-tile counts down to level 0
        _, ny, nx = grids[level - 1]
        up = acc[level].view(grids[level][1], grids[level][2]).repeat_interleave(2, 0).repeat_interleave(2, 1)
        acc[level - 1] += up[:ny, :nx].reshape(-1)
    count = acc[0][k0]
    if tiles.numel() == 0:
        return count
    _, ty, tx = grids[0]
    wide = tx * TILE
    cells = torch.full((ty * TILE * wide,), n, dtype=torch.int64).index_copy_(0, rows * wide + cols, torch.arange(n))
    offsets = (torch.arange(TILE)[:, None] * wide + torch.arange(TILE)).reshape(-1)     # a tile's cells
    # the open pairs' rays [p, TILE^2]; an empty cell holds a ray that stops at depth 0 (never crosses)
    sx, sy, wp = (torch.cat([x, x.new_zeros(1)]) for x in (sx, sy, wp))
    per = max(1, PAIRS // (TILE * TILE))
    for s in range(0, tiles.numel(), per):
        t = tiles[s:s + per]
        r = cells[((t // tx) * (TILE * wide) + (t % tx) * TILE)[:, None] + offsets]
        q = quads[s:s + per]
        a, c = sx[r], sy[r]
        row = qt[q]                                          # [p, 21]
        hit = None
        for k in range(4):
            e = torch.addcmul(row[:, 11 + 3 * k, None], row[:, 9 + 3 * k, None], a)
            e.addcmul_(row[:, 10 + 3 * k, None], c)
            hit = e >= 0 if hit is None else hit.logical_and_(e >= 0)
        plane = torch.addcmul(row[:, 8, None], row[:, 6, None], a)
        plane.addcmul_(row[:, 7, None], c)
        plane *= wp[r]
        hit.logical_and_(row[:, 5, None] < plane)
        pair, slot = hit.nonzero().unbind(1)
        count.index_add_(0, r[pair, slot], step[q[pair]])
    return count


def _one_per_cell(rows: torch.Tensor, cols: torch.Tensor) -> list[torch.Tensor]:
    """Ray subsets ``[k]`` (indices) in which no two rays share a cell; one subset when none do."""
    flat = rows * (int(cols.max()) + 1) + cols
    if int(torch.bincount(flat).max()) <= 1:
        return [torch.arange(rows.numel())]
    order = torch.sort(flat, stable=True).indices
    f = flat[order]
    first = torch.ones_like(f, dtype=torch.bool)
    first[1:] = f[1:] != f[:-1]
    pos = torch.arange(f.numel())
    rank = pos - torch.cummax(torch.where(first, pos, 0), 0).values
    return [order[rank == k] for k in range(int(rank.max()) + 1)]


def _pixel_cells(index: torch.Tensor, height: int, width: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(row, column) ``[N]`` of flat pixel indices ``[N]`` into ``[B, H, W]`` (shifts where H, W are powers of 2)."""
    if width & (width - 1) == 0 and height & (height - 1) == 0:
        sw = width.bit_length() - 1
        return (index >> sw) & (height - 1), index & (width - 1)
    flat = index % (height * width)
    rows = flat // width
    return rows, flat - rows * width


def count_depth_pass(entry: dict, quads: torch.Tensor, origins: torch.Tensor, dirs: torch.Tensor,
                     tmax: torch.Tensor, start: torch.Tensor, extent: float | None = None,
                     batch: torch.Tensor | None = None, eyes: torch.Tensor | None = None,
                     cells: tuple[torch.Tensor, torch.Tensor] | None = None) -> torch.Tensor:
    """Depth-pass counts ``[N]`` int64: ``start`` ``[N]`` plus the signed crossings of the volume quads
    ``[Q, 4, 3]`` by the rays (``origins``, unit ``dirs``) ``[N, 3]`` (world, float64) on (0, ``tmax`` ``[N]``).

    The rays of one origin are a camera's: ``batch`` ``[N]`` (the camera of each ray) and ``eyes``
    ``[B, 3]`` where known, else found among the origins. ``cells`` (rows, cols) ``[N]`` int64: the
    rays' pixels, for the tiles (else the screen points binned on a square grid). Every crossing is
    the exact float64 test of :func:`quad_planes`; tiles only decide, with a margin, pairs whose
    answer holds for all their rays. ``extent`` is not used (kept for callers)."""
    count = start.clone()
    if quads.shape[0] == 0 or origins.shape[0] == 0:
        return count
    if batch is None:
        eyes, batch = torch.unique(origins, dim=0, return_inverse=True)
    for b in range(eyes.shape[0]):
        if eyes.shape[0] > 1:
            idx = (batch == b).nonzero().flatten()
            dt, tm = dirs.T[:, idx], tmax[idx]                           # [3, n]
        else:
            idx, dt, tm = None, dirs.T.contiguous(), tmax
        if tm.numel() == 0:
            continue
        f = dt[:, ::max(1, tm.numel() // 4096)].sum(1)                   # about the mean direction
        f = f / f.norm().clamp_min(1e-300)
        h = torch.tensor([1.0, 0.0, 0.0] if abs(float(f[0])) < 0.9 else [0.0, 1.0, 0.0], dtype=F64)
        r = torch.linalg.cross(f, h)
        r = r / r.norm()
        u = torch.linalg.cross(r, f)
        frame = torch.stack([r, u, f])
        dx, dy, dz = dt
        w = dx * float(f[0]) + dy * float(f[1]) + dz * float(f[2])
        go = (tm > 0) & (w >= WIDE)
        idx = torch.arange(tm.numel()) if idx is None else idx
        if not bool(go.all()):
            wide = (tm > 0) & (w < WIDE)
            if wide.any():                                               # not one screen: every quad
                i = idx[wide]
                count[i] += count_bruteforce(entry, quads, origins[i], dirs[i], tmax[i], torch.zeros_like(count[i]))
            keep = go.nonzero().flatten()
            idx, dx, dy, dz, w, tm = idx[keep], dx[keep], dy[keep], dz[keep], w[keep], tm[keep]
            if idx.numel() == 0:
                continue
        sx = (dx * float(r[0]) + dy * float(r[1]) + dz * float(r[2])) / w
        sy = (dx * float(u[0]) + dy * float(u[1]) + dz * float(u[2])) / w
        wp = tm * w
        pl = quad_planes(quads, entry["normal"], entry["weight"], origins[idx[0]], frame)
        if cells is not None:                                            # pixels: one ray per cell
            count.index_add_(0, idx, _count_camera(pl, sx, sy, wp, cells[0][idx], cells[1][idx]))
            continue
        g = 1 << max(0, math.ceil(math.log2(max(1.0, math.sqrt(idx.numel())))))
        rows = ((sy - sy.min()) / float(sy.max() - sy.min() + 1e-300) * g).long().clamp(0, g - 1)
        cols = ((sx - sx.min()) / float(sx.max() - sx.min() + 1e-300) * g).long().clamp(0, g - 1)
        for part in _one_per_cell(rows, cols):
            count.index_add_(0, idx[part], _count_camera(pl, sx[part], sy[part], wp[part], rows[part], cols[part]))
    return count


def count_bruteforce(entry: dict, quads: torch.Tensor, origins: torch.Tensor, dirs: torch.Tensor,
                     tmax: torch.Tensor, start: torch.Tensor) -> torch.Tensor:
    """The same count as :func:`count_depth_pass` by testing every ray against every quad (torch,
    float64, all pairs; an oracle for the tests, ``[N]`` int64)."""
    normal, weight = entry["normal"], entry["weight"]
    count = start.clone()
    tri = torch.cat([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]], 0)
    nq = quads.shape[0]
    for s in range(0, origins.shape[0], 256):
        d = dirs[s:s + 256, None]
        hit = ray_triangle_hits(origins[s:s + 256], dirs[s:s + 256], tmax[s:s + 256], tri)
        # a ray through a quad's diagonal hits both halves: count each quad once
        hq = hit[:, :nq] | hit[:, nq:]
        facing = (normal[None] * d).sum(-1)
        step = torch.where(facing < 0, weight[None], -weight[None])
        count[s:s + 256] += (hq * step).sum(-1)
    return count


@register("shadow_volume")
class ShadowVolume(ShadowTechnique):
    """Crow's shadow volumes: silhouette edges extruded away from each light, depth-pass counting of front- minus
    back-facing volume faces along each pixel's eye ray, rasterised per camera; exact hard shadows"""
    survey = "§6.4.1 [14]"
    knob = None                          # no parameters (Technique's NoParams): shadow volumes are exact

    def precompute(self, scene) -> dict:
        """Per delta light: the volume quads of :func:`silhouette_quads` (float64 tensors), the light's
        ``kind``, and ``target`` ``[3]``: the point light's position or the direction towards a
        directional light; plus ``triangles`` ``[F, 3, 3]`` (the caps, for the eye's initial count) and
        ``extent``."""
        tri = world_triangles(scene)
        extent = scene_extent(scene)
        lights = []
        for light in delta_lights(scene):
            entry = silhouette_quads(tri, light, extent)
            entry["kind"] = light_kind(light)
            entry["target"] = (light.position if isinstance(light, PointLight) else -light.direction).to(F64)
            lights.append(entry)
        return {"lights": lights, "triangles": tri, "extent": extent}

    def eye_counts(self, state: dict, entry: dict, eyes: torch.Tensor) -> torch.Tensor:
        """Volumes containing each eye ``[B, 3]`` -> ``[B]`` int64 (Carmack's initial count)."""
        target = entry["target"][None].expand_as(eyes)
        return segment_hits(eyes, target, state["triangles"], directional=entry["kind"] == "directional")

    def rays(self, gbuffer):
        """(origins, unit directions ``[N, 3]``, stopping distances ``[N]``) of the primary rays, float64."""
        px = gbuffer.pixels()
        eyes = gbuffer.camera_positions().to(F64)
        o = eyes.expand(px.count, 3) if eyes.shape[0] == 1 else eyes[px.batch]
        d = px.position.to(F64) - o                    # a new tensor: the G-buffer's own stays as it is
        dist = d.norm(dim=-1)
        d /= dist.clamp_min(1e-300)[:, None]
        return o, d, dist

    def counts(self, gbuffer, state: dict, oracle: bool = False) -> list[torch.Tensor]:
        """Per light, the final depth-pass count of every foreground pixel ``[N]`` int64."""
        px = gbuffer.pixels()
        o, d, dist = self.rays(gbuffer)
        extent = float(state["extent"])
        tmax = dist - STOP * extent
        eyes = gbuffer.camera_positions().to(F64)
        # quads long enough to leave the hull of the scene and the eyes (no far cap is ever reached), and no
        # longer (the far corners' size enters the float64 plane and edge coefficients)
        tri = state["triangles"].reshape(-1, 3)
        pts = torch.cat([tri.min(0).values[None], tri.max(0).values[None], eyes], 0)
        length = 1.1 * float((pts.max(0).values - pts.min(0).values).norm()) + 1e-3 * extent
        cells = _pixel_cells(px.index, gbuffer.height, gbuffer.width)
        out = []
        for entry in state["lights"]:
            start = self.eye_counts(state, entry, eyes)
            start = start.expand(px.count).clone() if start.numel() == 1 else start[px.batch]
            quads = extrude(entry, length)
            if oracle:
                out.append(count_bruteforce(entry, quads, o, d, tmax, start))
            else:
                out.append(count_depth_pass(entry, quads, o, d, tmax, start, extent, px.batch, eyes, cells))
        return out

    def shade(self, gbuffer, scene, state):
        """``[B, H, W, 3]`` radiance in the G-buffer's dtype: exact direct light, 0 where the count > 0."""
        px = gbuffer.pixels()
        counts = self.counts(gbuffer, state)
        dtype = gbuffer.dtype
        return px.scatter(direct_delta(gbuffer, scene, visibility=lambda i, wi, dist: (counts[i] <= 0).to(dtype)))
