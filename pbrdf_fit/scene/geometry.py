"""Scene geometry: orthographic camera, unit sphere, mirror ground plane, local frames.

World frame: ground plane z = 0 (normal +z), unit sphere centred at (0, 0, 1) resting on it. The
orthographic camera looks from zenith θc at azimuth 0: light reaching it travels along
``c = (sin θc, 0, cos θc)``; camera rays travel along ``−c``. One ray per pixel centre (no
anti-aliasing: limb pixels are classified by their centre).

A camera ray first tests the sphere (a *direct* sphere pixel). Otherwise, for ``mirror_sphere``,
it hits the ground, is reflected ``d → (dx, dy, −dz)`` and may then hit the sphere (a
*mirror-image* pixel) or go to the sky (a *ground* pixel). For ``sphere`` a miss is a *sky* pixel.

Stokes frames (DESIGN §3: ``s = unit(z × k)``, ``p = k × s`` for a beam along ``k``):

* the camera frame is ``h = (0, 1, 0)`` (image right) and ``up = c × h`` (image up), i.e. the
  s/p basis of the beam ``c`` relative to the ground normal: S1 > 0 is horizontal, AoP is
  measured from image-right towards image-up;
* at a sphere point with normal ``n`` the light leaves along ``v`` (``c`` for direct pixels, the
  mirrored ``(cx, cy, −cz)`` for mirror-image pixels) in the local basis ``s = unit(n × v)``;
* each pixel's *target* basis is ``(h, v × h)``: the camera frame for direct pixels and the mirror's
  own incident basis for mirror-image pixels, whose reflected basis is again the camera frame —
  so the mirror acts as ``diag(1, 1, −1, −1)`` between the two (perfect conductor, DESIGN §4).

Sun geometry follows the model's convention (DESIGN §3): local x̂ along the tangential part of the
incident propagation vector ``−ℓ`` (ℓ points at the sun), ŷ = n × x̂, φ = atan2(v·ŷ, v·x̂), so φ = 0
is the specular (forward) side, exactly as ``pf.mueller_brdf`` expects.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["REGIONS", "SceneGeometry", "SunGeometry", "camera_direction", "trace",
           "sun_geometry", "incidence_angles", "rotation_angle"]

#: pixel classes of :attr:`SceneGeometry.region`
REGIONS = {"sky": 0, "ground": 1, "sphere": 2, "mirror_image": 3}
_TINY = 1e-12
_FAR = 10.0          # ray origins lie this far from the origin along c (outside the scene)
_MARGIN = 1.05       # field of view margin around the sphere (and its mirror image)
H_CAMERA = np.array([0.0, 1.0, 0.0])


def _unit(a):
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def camera_direction(view_zenith_deg: float) -> np.ndarray:
    """Unit vector ``c`` along which light travels to the camera."""
    t = np.radians(view_zenith_deg)
    return np.array([np.sin(t), 0.0, np.cos(t)])


@dataclass
class SceneGeometry:
    """Per-pixel geometry of one scene (sphere samples are the direct + mirror-image pixels).

    Attributes
    ----------
    region : (H, W) uint8
        Codes of :data:`REGIONS`.
    index : (n,) int
        Flat pixel index of each sphere sample.
    mirrored : (n,) bool
        True for mirror-image samples.
    normal, view : (n, 3)
        Unit surface normal and the direction ``v`` in which light leaves towards the camera.
    theta_v : (n,)
        View zenith w.r.t. the local normal (radians, [0, π/2]).
    s_local : (n, 3)
        Local s axis ``unit(n × v)`` (``h`` where ``v ∥ n``, where the basis is arbitrary).
    p_target : (n, 3)
        Second axis of the target basis ``(h, v × h)``.
    """

    region: np.ndarray
    index: np.ndarray
    mirrored: np.ndarray
    normal: np.ndarray
    view: np.ndarray
    theta_v: np.ndarray
    s_local: np.ndarray
    p_target: np.ndarray

    @property
    def shape(self):
        return self.region.shape

    @property
    def n_samples(self) -> int:
        return int(self.index.size)


def _hit_sphere(o, d):
    """Nearest t > 0 of rays o + t d on the unit sphere centred at (0, 0, 1) (inf for a miss)."""
    oc = o - np.array([0.0, 0.0, 1.0])
    b = _dot(oc, d)
    disc = b * b - (_dot(oc, oc) - 1.0)
    root = np.sqrt(np.where(disc > 0, disc, 0.0))
    t = -b - root
    return np.where((disc > 0) & (t > _TINY), t, np.inf)


def trace(size: int, view_zenith_deg: float, mirror: bool) -> SceneGeometry:
    """Classify the pixels of a ``size × size`` image and return their :class:`SceneGeometry`.

    The field of view is a square that frames the sphere (and for ``mirror`` its mirror image
    centred at z = −1) with a 5 % margin. Row 0 is the top of the image, column 0 the left.
    """
    c = camera_direction(view_zenith_deg)
    up = np.cross(c, H_CAMERA)
    sin_c = float(np.sin(np.radians(view_zenith_deg)))
    centre = 0.0 if mirror else sin_c                  # image-plane height of the frame centre
    half = _MARGIN * ((1.0 + sin_c) if mirror else 1.0)
    u = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    x, y = np.meshgrid(u * half, centre - u * half)     # (row, column): y decreases downwards
    o = (x[..., None] * H_CAMERA + y[..., None] * up + _FAR * c).reshape(-1, 3)
    d = np.broadcast_to(-c, o.shape)
    t = _hit_sphere(o, d)
    direct = np.isfinite(t)
    region = np.full(o.shape[0], REGIONS["sky"], np.uint8)
    region[direct] = REGIONS["sphere"]
    points = [o[direct] + t[direct, None] * d[direct]]
    views = [np.broadcast_to(c, points[0].shape)]
    index = [np.flatnonzero(direct)]
    mirrored = [np.zeros(index[0].size, bool)]
    if mirror and c[2] > _TINY:
        rest = np.flatnonzero(~direct)
        tg = -o[rest, 2] / d[rest, 2]
        g = o[rest] + tg[:, None] * d[rest]
        dm = d[rest] * np.array([1.0, 1.0, -1.0])
        t2 = _hit_sphere(g, dm)
        hit = np.isfinite(t2)
        region[rest] = REGIONS["ground"]
        region[rest[hit]] = REGIONS["mirror_image"]
        points.append(g[hit] + t2[hit, None] * dm[hit])
        views.append(-dm[hit])
        index.append(rest[hit])
        mirrored.append(np.ones(int(hit.sum()), bool))
    p = np.concatenate(points)
    v = np.concatenate(views)
    n = _unit(p - np.array([0.0, 0.0, 1.0])) if p.size else p
    cos_v = np.clip(_dot(n, v), 0.0, 1.0)
    s = np.cross(n, v)
    norm = np.linalg.norm(s, axis=-1)
    s = np.where(norm[:, None] > _TINY, s / np.where(norm > _TINY, norm, 1.0)[:, None], H_CAMERA)
    return SceneGeometry(region.reshape(size, size), np.concatenate(index),
                         np.concatenate(mirrored), n, v, np.arccos(cos_v), s,
                         np.cross(v, H_CAMERA))


@dataclass
class SunGeometry:
    """Local angles of the sun at the lit sphere samples (``lit`` selects them).

    ``theta_i``, ``theta_r``, ``phi`` (radians) are ready for ``pf.mueller_brdf``; ``s_out`` is
    the model's scattered s axis ``−sin φ x̂ + cos φ ŷ`` (= ``unit(n × v)`` wherever θr > 0, and
    the model's own θr → 0 limit where θr = 0).
    """

    lit: np.ndarray
    theta_i: np.ndarray
    theta_r: np.ndarray
    phi: np.ndarray
    s_out: np.ndarray


def sun_geometry(geom: SceneGeometry, zenith_deg: float, azimuth_deg: float) -> SunGeometry:
    """Sun incidence at each sphere sample: lit where n·ℓ > 0 (the sphere is convex, so this is
    exactly its self-shadowing; the mirror casts no shadow on the sphere)."""
    tz, az = np.radians(zenith_deg), np.radians(azimuth_deg)
    ell = np.array([np.sin(tz) * np.cos(az), np.sin(tz) * np.sin(az), np.cos(tz)])
    n, v = geom.normal, geom.view
    cos_i = _dot(n, np.broadcast_to(ell, n.shape))
    lit = cos_i > 0
    theta_i, phi, s_out = incidence_angles(n[lit], v[lit], np.broadcast_to(ell, n[lit].shape))
    return SunGeometry(lit, theta_i, geom.theta_v[lit], phi, s_out)


def incidence_angles(n, v, ell):
    """Model angles (θi, φ) and scattered s axis of light arriving from ``ell`` (unit vectors
    ``(..., 3)`` pointing at the source, n·ℓ ≥ 0) and leaving along ``v`` at normal ``n``.

    Local x̂ is the tangential part of the incident propagation vector −ℓ, ŷ = n × x̂,
    φ = atan2(v·ŷ, v·x̂) (φ = 0 the specular side, DESIGN §3); ``s_out = −sin φ x̂ + cos φ ŷ`` is
    the model's scattered s axis (= unit(n × v) wherever θr > 0). Where ℓ ∥ n the tangential part
    of v (or, at normal view as well, any tangent) stands in for x̂: φ is then immaterial.
    """
    cos_i = _dot(n, ell)
    kt = -(ell - cos_i[..., None] * n)                # tangential part of k_i = −ℓ
    vt = v - _dot(n, v)[..., None] * n
    other = np.where(np.abs(n[..., :1]) < 0.9, np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
    fallback = np.where(np.linalg.norm(vt, axis=-1)[..., None] > _TINY, vt, np.cross(n, other))
    x = np.where(np.linalg.norm(kt, axis=-1)[..., None] > _TINY, kt, fallback)
    x = _unit(x)
    y = np.cross(n, x)
    phi = np.arctan2(_dot(v, y), _dot(v, x))
    s_out = -np.sin(phi)[..., None] * x + np.cos(phi)[..., None] * y
    return np.arccos(np.clip(cos_i, 0.0, 1.0)), phi, s_out


def rotation_angle(s_from, p_target):
    """Angle η of the local s axis in the target basis ``(h, p_target)``: η = atan2(s·p, s·h).

    Stokes vectors transform as S1' = cos 2η S1 − sin 2η S2, S2' = sin 2η S1 + cos 2η S2
    (:func:`pbrdf_fit.scene.stokes.rotate`); both bases share the propagation direction.
    """
    return np.arctan2(_dot(s_from, p_target), s_from @ H_CAMERA)
