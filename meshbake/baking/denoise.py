"""Chart-aware denoising of the ray-traced maps (ao, bent_normal, thickness) with Open Image Denoise.

Contract
- The only module that imports ``pyoidn`` (the ``meshbake[denoise]`` extra), and only inside
  functions: ``available()`` says whether it imports; ``require()`` raises a one-line
  ``UsageError`` naming the extra (``--denoise on`` without it, before any work).
- ``chosen(settings)``: the maps of the bake to denoise. ``--denoise`` (``denoise=``): off; on
  (every ao / bent_normal / thickness map baked); auto (default): the ao and thickness maps cast
  with fewer than :data:`AUTO_BELOW` rays per texel, when the extra is installed (else none: a
  silent no-op); bent normals only with on (:data:`AUTO_MAPS`).
- ``default_ao_rays()``: the ``ao_rays`` a bake uses when it is not given: :data:`DENOISED_AO_RAYS`
  with the extra installed (the smallest count meeting the accuracy targets once denoised: on
  the floor beside a wall, the pits and a scan with deep concavities, ``benchmarks/bench_denoise.py``
  and ``bench_denoise_scan.py``), else :data:`PLAIN_AO_RAYS`.
- ``face_charts(uv, faces, vertices)``: the UV chart of each face: faces joined where they share a
  corner with the same UV and the same 3D position (a seam splits charts, a split normal does not).
- ``denoise_maps(maps, chart, hit, names)``: denoises ``maps[name]`` ((H, W) or (H, W, 3), before
  padding) in place, chart by chart: each chart is cut out with a margin, every texel of the cut
  that is not one of the chart's own hit texels takes the value of its nearest such texel (the
  chart's own values dilated: no other chart is seen), the cut is filtered (OIDN's RT filter on
  linear HDR values: it keeps more detail than RTLightmap on the pitted case, the one of the two
  meeting its Laplacian target there; on the koala scan RTLightmap keeps more, measured in
  docs/maps.md) and only the chart's hit texels are written back; where the input is smooth (departs from its 3 x 3 mean by less than
  :data:`FLAT` within 5 x 5 texels) it is kept, blended towards the filtered value as that grows
  (OIDN moves a constant or smooth image by up to a few percent, measured); only the box around the rough
  texels, grown by :data:`MARGIN`, is filtered, and a constant chart not at all. Then, for ao, each
  texel's change is clipped to :data:`KEEP_SIGNAL` noise deviations (the noise's scale measured on
  the map itself, :func:`_keep_signal`): the filter may take the noise away, not a texel that stands
  out from its chart beyond the noise. ao is clipped to [0, 1], thickness stays >= 0 (filtered over its
  chart's maximum), bent normals are filtered as directions ((v + 1) / 2 per component) and
  renormalised. Returns {name: seconds}.
"""

from __future__ import annotations

import numpy as np

from meshbake.core import extras

AUTO_BELOW = 256  # auto denoises a map cast with fewer rays per texel than this
# ... of these: bent normals only with --denoise on (filtered as an image, an open surface's bent normals
# drift up to 1.2 deg from its normal map, measured; undenoised they agree to 0.1 deg)
AUTO_MAPS = ("ao", "thickness")
PLAIN_AO_RAYS = 128  # the default ao_rays without the denoiser
DENOISED_AO_RAYS = 160  # ... and with it: the fewest (in steps of 32) meeting every target on the wall, the pits
# at 64^2 and 96^2 (benchmarks/bench_denoise.py) and a scan with deep concavities, the Stanford dragon decimated
# to 20,000 triangles and unwrapped into 529 charts, at 512^2 (bench_denoise_scan.py: 0.0058 / 0.025 / 0.901;
# 112 rays 0.0069 / 0.030 / 0.871, 192 rays 0.0053 / 0.024 / 0.913). An open surface costs the same whatever the
# count (the AO's probe: meshbake.maps.ao.PROBE_RAYS), so the extra rays go where the surface occludes itself.
# On the koala, a scan with little AO detail against the noise, every count meets the error targets and none
# below AUTO_BELOW the Laplacian one
MARGIN = 8  # texels of the chart's own dilated values around it in each cut
MIN_CUT = 16  # OIDN's filter is unreliable on tinier images: small cuts are grown to this
KEEP_SIGNAL = 2.0  # noise deviations a filtered ao texel may move (see _keep_signal)
KEEP_EDGE = 0.5  # ... on a chart's edge
FLAT = 0.005  # an input departing less from its local mean is taken as noise-free, filtered less
EXTRA = "meshbake[denoise]"


def available() -> bool:
    return extras.available("pyoidn")


def require() -> None:
    extras.require("pyoidn", f"--denoise on needs Open Image Denoise: pip install '{EXTRA}' (the pyoidn package)")


def default_ao_rays() -> int:
    return DENOISED_AO_RAYS if available() else PLAIN_AO_RAYS


def _rays(settings, name) -> int:
    return settings.option("thickness_rays" if name == "thickness" else "ao_rays")


def chosen(settings) -> list:
    from meshbake.maps.catalogue import OPTIONS

    mode = settings.option("denoise")
    names = [m for m in settings.maps if m in OPTIONS["denoise"].maps]
    if mode == "off" or not names:
        return []
    if mode == "on":
        return names
    if not available():
        return []
    return [m for m in names if m in AUTO_MAPS and _rays(settings, m) < AUTO_BELOW]


def face_charts(uv, faces, vertices) -> np.ndarray:
    """(F,) chart label per face: faces sharing a corner of the same UV and 3D position are one chart."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    faces = np.asarray(faces)
    corner = np.column_stack([np.asarray(uv, np.float64)[faces.reshape(-1)],
                              np.asarray(vertices, np.float64)[faces.reshape(-1)]])
    scale = np.maximum(np.abs(corner).max(axis=0), 1e-30)
    key = np.round(corner / scale * 1e7).astype(np.int64)
    _, point = np.unique(key, axis=0, return_inverse=True)
    point = point.reshape(-1)
    face = np.repeat(np.arange(len(faces)), 3)
    n = len(faces) + point.max() + 1
    graph = coo_matrix((np.ones(len(face)), (face, len(faces) + point)), shape=(n, n))
    return connected_components(graph, directed=False)[1][:len(faces)]


def _cut(box, shape):
    """(row slice, column slice) of the chart's ``box`` grown by MARGIN (and to MIN_CUT where the map allows)."""
    out = []
    for sl, n in zip(box, shape):
        lo, hi = sl.start, sl.stop
        grow = max(MARGIN, -(-(MIN_CUT - (hi - lo)) // 2))
        out.append(slice(max(0, lo - grow), min(n, hi + grow)))
    return tuple(out)


def _to_rgb(name, values, own):
    """(H, W, 3) float32 non-negative image of a cut, and the function turning the filtered image back."""
    if name == "bent_normal":
        def back(img):
            v = img * 2.0 - 1.0
            return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
        return (values * 0.5 + 0.5).astype(np.float32), back
    scale = 1.0 if name == "ao" else max(float(values[own].max()), 1e-30)
    hi = 1.0 if name == "ao" else np.inf

    def back(img):
        return np.clip(img.mean(axis=-1) * scale, 0.0, hi)
    return np.repeat((values / scale).astype(np.float32)[..., None], 3, axis=-1), back


def _filter(img):
    import pyoidn

    h, w = img.shape[:2]
    ph, pw = max(0, MIN_CUT - h), max(0, MIN_CUT - w)
    if ph or pw:  # a map smaller than a cut: the edges repeated
        img = np.pad(img, ((0, ph), (0, pw), (0, 0)), mode="edge")
    out = pyoidn.denoise(np.ascontiguousarray(img), filter_type="RT", hdr=True, quality="high")
    return out[:h, :w]


def _blend_weight(img):
    """Per texel, how much of the filtered value to take: OIDN moves a constant or smoothly varying image by up
    to a few percent (an open chart of AO 1 came out 0.98, an open bent normal 2 degrees off its normal), so
    where the input is smooth it is kept. Noise estimate: the input's largest departure from its 3 x 3 mean
    within 5 x 5 texels; the weight is it over :data:`FLAT`, at most 1."""
    from scipy import ndimage

    rough = np.abs(img - ndimage.uniform_filter(img, size=(3, 3, 1))).max(axis=-1)
    return np.minimum(ndimage.maximum_filter(rough, size=5) / FLAT, 1.0)[..., None]


def _varies(values) -> bool:
    return bool(len(values)) and bool((values != values[0]).any())


def _filtered(img, gray=False):
    """The cut filtered where it is rough (see :func:`_blend_weight`), the input where it is smooth. Only the
    rough texels' surroundings go through OIDN: each group of rough texels (grown by MARGIN, so the filter sees
    their neighbourhood) in a box of its own. A mostly open chart with a few occluded texels costs a few small
    filters, not one over its whole cut; a noisy chart is one group, its whole cut. ``gray``: the three
    channels are one value (ao, thickness), so the roughness is measured on one."""
    from scipy import ndimage

    w = _blend_weight(img[..., :1] if gray else img)
    near = ndimage.maximum_filter(w[..., 0] > 0, size=2 * MARGIN + 1)
    if not near.any():
        return img
    groups, _ = ndimage.label(near, structure=np.ones((3, 3)))
    out = img.copy()
    for k, box in enumerate(ndimage.find_objects(groups), start=1):
        box = _cut(box, near.shape) if any(b.stop - b.start < MIN_CUT for b in box) else box
        mine = groups[box] == k
        out[box][mine] = _filter(img[box])[mine]
    return img + w * (out - img)


def denoise_maps(maps: dict, chart: np.ndarray, hit: np.ndarray, names) -> dict:
    import time

    from scipy import ndimage

    seconds = dict.fromkeys(names, 0.0)
    noisy = {name: maps[name].copy() for name in names if name == "ao"}
    label = np.where(hit, chart, -1)
    for k, box in enumerate(ndimage.find_objects(label + 1)):  # the bounding box of each chart's hit texels
        if box is None:
            continue
        rs, cs = _cut(box, label.shape)
        own = label[rs, cs] == k
        varying = [name for name in names if _varies(maps[name][rs, cs][own])]
        if not varying:  # a constant chart (an open one: AO 1): the filter would keep it
            continue
        _, (ri, ci) = ndimage.distance_transform_edt(~own, return_indices=True)
        for name in varying:
            t0 = time.perf_counter()
            m = maps[name]
            cut = m[rs, cs][ri, ci]  # the chart's own values, dilated over the cut
            img, back = _to_rgb(name, cut, own)
            filtered = back(_filtered(img, gray=name != "bent_normal"))
            m[rs, cs][own] = filtered[own]
            seconds[name] += time.perf_counter() - t0
    for name, before in noisy.items():
        t0 = time.perf_counter()
        _keep_signal(maps[name], before, label)
        seconds[name] += time.perf_counter() - t0
    return {name: round(s, 4) for name, s in seconds.items()}


def _keep_signal(ao, noisy, label) -> None:
    """Undo what the filter took beyond the noise: each texel's change is clipped to KEEP_SIGNAL noise
    deviations (KEEP_EDGE on a chart's edge). The AO's noise has the spread c sqrt(p (1 - p)) of a mean
    of hits or misses (c below the binomial 1 / sqrt(rays): the rays are a lattice, not random); c is
    measured on the map itself, as the median change over that shape. A texel that stands out from its
    chart by more than noise keeps most of its value, where the filter would smooth it away into its
    neighbours. On a chart's edge (a texel with a neighbour outside its chart) the sample's normal can
    face a neighbouring face (AO 0.3 beside 0.9, in a many-ray reference too), and the filter sees the
    chart's dilated copies beyond it: there its change is trusted least."""
    flat, before = ao.reshape(-1), noisy.reshape(-1)  # only the texels the filter moved are read
    moved = np.flatnonzero((label.reshape(-1) >= 0) & (flat != before))
    if not len(moved):
        return
    change = flat[moved] - before[moved]
    p = np.clip(flat[moved], 0.0, 1.0)
    shape = np.sqrt(p * (1.0 - p) + 1e-4)
    c = 1.4826 * float(np.median(np.abs(change) / shape))
    limit = np.where(_on_edge(label, moved), KEEP_EDGE, KEEP_SIGNAL) * c * shape
    flat[moved] = before[moved] + np.clip(change, -limit, limit)
    if not np.shares_memory(flat, ao):  # ao was not contiguous: reshape copied it
        ao[...] = flat.reshape(ao.shape)


def _on_edge(label, texels) -> np.ndarray:
    """Whether each of ``texels`` (flat indices) has one of its 8 neighbours in another chart or none (a
    neighbour off the map does not count: the map's edge is not a chart's)."""
    h, w = label.shape
    r, col = np.divmod(texels, w)
    own = label.reshape(-1)[texels]
    edge = np.zeros(len(texels), bool)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if dr or dc:
                rr, cc = r + dr, col + dc
                inside = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
                edge |= inside & (label[np.clip(rr, 0, h - 1), np.clip(cc, 0, w - 1)] != own)
    return edge
