"""Load-time checks of a scene's particles: overlaps, walls, friction pairs (host, numpy)."""

from __future__ import annotations

import numpy as np

from .config import SceneConfig, SceneError
from .generate import ParticleArrays
from .walls import WallSet


def close_pairs(
    pos: np.ndarray, r: np.ndarray, period: float | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All pairs within 2 r_max on a hashed grid (vectorised numpy): i, j, surface gap (m)."""
    cell = 2.0 * float(r.max())
    nxp = None
    if period is not None:
        nxp = max(1, int(period // cell))
        cell = max(cell, period / nxp)
    c = np.floor(pos / cell).astype(np.int64)
    if nxp is not None:
        c[:, 0] %= nxp
    big = np.int64(1 << 31)
    key = c[:, 0] * big + c[:, 1]
    order = np.argsort(key, kind="stable")
    ks = key[order]
    out_i, out_j = [], []
    n = len(r)
    for dx, dy in ((0, 0), (1, -1), (1, 0), (1, 1), (0, 1)):
        cx = c[:, 0] + dx
        if nxp is not None:
            if nxp < 3 and dx != 0:
                continue  # fewer than three columns: (0, 0) and the wrap below cover them
            cx %= nxp
        tk = cx * big + c[:, 1] + dy
        lo = np.searchsorted(ks, tk, "left")
        cnt = np.searchsorted(ks, tk, "right") - lo
        ii = np.repeat(np.arange(n), cnt)
        start = np.repeat(lo - (np.cumsum(cnt) - cnt), cnt)
        jj = order[start + np.arange(ii.size)]
        keep = ii < jj if (dx, dy) == (0, 0) else ii != jj
        out_i.append(ii[keep])
        out_j.append(jj[keep])
    i = np.concatenate(out_i)
    j = np.concatenate(out_j)
    if nxp is not None and nxp < 3:  # tiny periodic box: check every pair directly
        i, j = np.triu_indices(n, 1)
    d = pos[j] - pos[i]
    if period is not None:
        d[:, 0] -= period * np.round(d[:, 0] / period)
    gap = np.hypot(d[:, 0], d[:, 1]) - r[i] - r[j]
    return i, j, gap


def check_particles(scene: SceneConfig, p: ParticleArrays, walls: WallSet) -> None:
    """Refuse particles that overlap each other or a wall deeper than
    contact.max_overlap_ratio of R* at the start (the overlap the time step is sized for), and
    particles on the wrong side of a wall. Shallower overlaps, such as those of a settled
    packing read from a file, are contacts and start with zero tangential history."""
    check_gap(scene, p)
    pos = np.stack([p.x, p.y], axis=1)
    ratio = scene.contact.max_overlap_ratio
    period = None
    if scene.domain.periodic_x:
        period = scene.domain.xmax - scene.domain.xmin  # type: ignore[operator]
    if p.n > 1:
        i, j, gap = close_pairs(pos, p.radius, period)
        r_star = p.radius[i] * p.radius[j] / (p.radius[i] + p.radius[j])
        bad = np.nonzero(gap < -ratio * r_star)[0]
        if bad.size:
            k = bad[np.argmin(gap[bad])]
            a, b = int(min(i[k], j[k])), int(max(i[k], j[k]))
            raise SceneError(
                "particles",
                f"particles {a} and {b} overlap by {-gap[k]:.3g} m at the start (centres "
                f"({pos[a, 0]:g}, {pos[a, 1]:g}) and ({pos[b, 0]:g}, {pos[b, 1]:g}), radii "
                f"{p.radius[a]:g} and {p.radius[b]:g}), deeper than contact.max_overlap_ratio "
                f"= {ratio:g} of R*; separate them",
            )
    if walls.n:
        dist = walls.gap(pos) - p.radius[:, None]
        for k in range(walls.n):
            bad = np.nonzero(dist[:, k] < -ratio * p.radius)[0]
            if bad.size:
                q = int(bad[0])
                kind = "halfplane" if walls.kind[k] == 0 else "segment"
                raise SceneError(
                    "particles",
                    f"particle {q} at ({p.x[q]:g}, {p.y[q]:g}) with radius {p.radius[q]:g} m is "
                    f"outside or inside the wall {walls.labels[k]} ({kind}) by "
                    f"{-dist[q, k]:.3g} m (more than contact.max_overlap_ratio = {ratio:g} of "
                    f"its radius); move it to the free side",
                )


def check_gap(scene: SceneConfig, p: ParticleArrays) -> None:
    """With an enabled development field, every particle centre starts in the gap
    0 <= y <= forces.electrostatic.gap, where the field of Eqs. 32-38 holds (outside it the
    field would be that of the nearest electrode: clamped, not physical)."""
    es = scene.forces.electrostatic
    if es is None or not es.enabled or p.n == 0:
        return
    h = es.gap
    out = np.nonzero((p.y < -1e-9 * h) | (p.y > h * (1 + 1e-9)))[0]
    if out.size:
        q = int(out[0])
        raise SceneError(
            f"particles.{int(p.group[q])}",
            f"particle {q} starts at y = {p.y[q]:g} m, outside the gap 0 <= y <= "
            f"forces.electrostatic.gap = {h:g} m where the development field holds (the OPC "
            f"at y = 0, the roll at y = gap); {out.size} particle(s) are outside: move them "
            "into the gap or widen it",
        )


def check_friction(scene: SceneConfig, p: ParticleArrays, walls: WallSet) -> None:
    """Every material pair that can touch needs a friction coefficient."""
    names = list(scene.materials)
    mats, count = np.unique(p.material, return_counts=True)
    used = [int(u) for u in mats]
    many = {int(u) for u, c in zip(used, count) if c > 1}
    pairs = [(a, b) for a in used for b in used if a != b or a in many]
    pairs += [(a, int(walls.material[k])) for a in used for k in range(walls.n)]
    for a, b in pairs:
        keys = (f"{names[a]}/{names[b]}", f"{names[b]}/{names[a]}")
        if not any(k in scene.friction for k in keys):
            raise SceneError(
                "friction",
                f"no coefficient for the pair '{names[a]}/{names[b]}', which can touch; "
                f"add friction: {{'{names[a]}/{names[b]}': <mu>}}",
            )
