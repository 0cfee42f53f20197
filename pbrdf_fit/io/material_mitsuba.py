"""Mitsuba 3 export: the interpolated material as a ``measured_polarized`` pBSDF tensor file.

What Mitsuba loads (read from mitsuba3 v3.9.1, ``src/bsdfs/measured_polarized.cpp``, its
constructor and ``eval``; ``src/core/tensor.cpp``; ``include/mitsuba/core/distr_2d.h``
``Marginal2D``; ``include/mitsuba/render/mueller.h``; ``include/mitsuba/render/fresnel.h``):

* A *tensor file* (``TensorFile``; the KAIST ``.pbsdf`` files are such files): the 12-byte
  header ``tensor_file\\0``, version bytes (1, 0), a uint32 field count, then per field its name
  (uint16 length + UTF-8), uint16 ndim, uint8 dtype code, uint64 data offset and ndim uint64 sizes;
  the data follow, 8-byte aligned, little-endian, C order (:func:`write_tensor_file`).
* Fields (the five wavelength nodes: the ends of the material's range and three chosen where
  linear interpolation in λ is worst, :func:`adapted_wavelength_nodes`): ``phi_d``, ``theta_d``, ``theta_h`` — float32, shape (1, n), radians, increasing (any
  spacing: the plugin's ``Marginal2D`` finds the interval and interpolates linearly, clamping
  outside the range); ``wvls`` — uint16, nm, and **exactly 5 of them** (the constructor copies
  ``wvls[0..4]`` into a fixed ``float[5]``); ``M`` — float32, shape
  (n_phi_d, n_theta_d, n_theta_h, 5, 4, 4), ``M[..., i, j]`` the Mueller element (i, j)
  (``Point2f(j/3, i/3)`` in ``eval``). Evaluation is multilinear in (φd, θd, θh, λ); a NaN F00
  zeroes the matrix and F00 is clamped at 0. Outside the wavelength nodes Mitsuba holds the end
  values (it does not refuse): the sidecar says so.
* Directions (``eval``, radiance mode): light arrives along ``-wo`` and leaves along ``+wi``; the
  pair is rotated about z and turned into Rusinkiewicz angles with ``i = wo`` (toward the light),
  ``o = wi`` (toward the viewer): ``h = unit(i + o)``, ``b = unit(n × h)``, ``t = unit(b × h)``,
  ``θh = acos(n·h)``, ``θd = acos(h·i)``, ``φd = atan2(b·i', t·i')`` with i' the part of i
  normal to h (:func:`rusinkiewicz`, :func:`rusinkiewicz_directions`).
* Stokes frames of the tabulated matrix (the plugin's "Figure 4"): input beam along
  ``zo = −i`` with x-axis ``xo = yo × zo``, ``yo = unit(to × zo)``, ``to = unit((i − o) × zo)``;
  output beam along ``zi = o`` with ``xi = yi × zi``, ``yi = unit(ti × zi)``,
  ``ti = unit((o − i) × zi)``. They are built from the plane of the two beams, not from the
  normal: out of the plane of incidence they differ from SCATMECH's s = unit(z × k) by a rotation
  (:func:`table_frames`). In the specular plane both are (s, p) (checked in the tests).
* Mitsuba's Stokes vector in a basis x has y = forward × x (``rotate_stokes_basis``: +45° is
  (x + y)/√2), as SCATMECH's (s, p = k × s): S0–S2 agree. Its circular sign does not: its Fresnel
  code takes κ negative (``fresnel_polarized``: "assume that 'kappa' is negative"), so a metal's
  m23/m32 (and every element coupling S3 to S0–S2) have the opposite sign of SCATMECH's
  (DESIGN §3). The table is written in Mitsuba's convention: D·M·D, D = diag(1, 1, 1, −1).

Our Mueller BRDF F(θi, θr, φ) (DESIGN §3: k_i = (sin θi, 0, −cos θi), φ = 0 forward) maps
Stokes in (s_i, p_i) to Stokes in (s_r, p_r). A node (φd, θd, θh) gives the directions i, o; then
θi = θ(i), θr = θ(o), φ = az(o) − az(i) − π, and the tabulated matrix is
T = D · R(s_r → xi) · F · R(s_i → xo)ᵀ · D (R: Mitsuba's ``rotator`` of the signed angle about the
beam; :func:`to_mitsuba_frames`). Beams along z use SCATMECH's limit bases
(s = (−sin a, cos a, 0) with a the beam's azimuth, as :mod:`pbrdf_fit.physics.geometry`), so θ = 0
nodes are finite.

Nodes below the horizon (the KAIST files put NaN there) hold the value at the same azimuths with
the polar angles clamped to 87° (``fill_theta``), so that queries just above the horizon
interpolate towards a finite neighbour instead of a NaN that would zero them. For models that
grow without bound at grazing (G = 1) this fill dominates the error within a degree or two of the
horizon; the whole-hemisphere record shows it, the record inside 80° does not. Measured on
DESIGN §7's paint (G = 1, σ = 0.05), default grid: clamping to 89.9° gave the table a DHR(85°)
of 1.29 (exact 1.064) and a whole-hemisphere worst relative F00 error of 6e4; 87° gives 1.082
and 1.8e2 (inside 80° both 0.061). The trade-off is material-dependent: on the V-groove
shadowed paint of the tests 87° raises the whole-hemisphere 99th-percentile relative F00 error
from 1.6% to 2.8% (worst 12 → 24; inside 80° unchanged, 0.036). ``fill_theta`` is an argument.

The tabulation error is measured, not assumed: at random (ωi, ωo, λ) the table is looked up the
way Mitsuba does (:func:`lookup`, checked against Mitsuba itself in the tests), converted back to
SCATMECH frames and compared with ``material.mueller``; the largest relative F00 error and the
largest absolute error of the normalized elements F_ij/F00 go into ``NAME.pbsdf.json``.
"""

from __future__ import annotations

import json
import struct
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .._io_util import atomic_path, write_text_atomic
from .._json import jsonable
from .._version import __version__
from ..errors import DataError
from .material_dirsig import check_name, refuse_unless_forced

__all__ = ["MitsubaGrid", "export_mitsuba", "write_tensor_file", "read_tensor_file",
           "rusinkiewicz", "rusinkiewicz_directions", "table_frames", "scatmech_angles",
           "to_mitsuba_frames", "from_mitsuba_frames", "tabulate", "lookup", "tabulation_error",
           "wavelength_nodes", "adapted_wavelength_nodes", "random_pairs", "D_CIRCULAR",
           "N_WAVELENGTHS"]

N_WAVELENGTHS = 5                       # fixed by measured_polarized.cpp (float wavelengths[5])
D_CIRCULAR = np.diag([1.0, 1.0, 1.0, -1.0])
_FILL_THETA = np.radians(87.0)   # below-horizon nodes: see the module docstring
_DTYPES = {np.dtype(np.uint8): 1, np.dtype(np.int8): 2, np.dtype(np.uint16): 3,
           np.dtype(np.int16): 4, np.dtype(np.uint32): 5, np.dtype(np.int32): 6,
           np.dtype(np.uint64): 7, np.dtype(np.int64): 8, np.dtype(np.float16): 9,
           np.dtype(np.float32): 10, np.dtype(np.float64): 11}   # mitsuba/python/tensor_io.py


@dataclass(frozen=True)
class MitsubaGrid:
    """Node counts of the table. θh nodes are (π/2)·u², u uniform (dense at the specular peak,
    as MERL's tables), θd uniform on [0, π/2], φd uniform on [−π, π]."""

    n_phi_d: int = 73
    n_theta_d: int = 46
    n_theta_h: int = 91

    def axes(self):
        if min(self.n_phi_d, self.n_theta_d, self.n_theta_h) < 2:
            raise DataError(f"Mitsuba grid {self} needs at least 2 nodes per axis")
        u = np.linspace(0.0, 1.0, self.n_theta_h)
        return (np.linspace(-np.pi, np.pi, self.n_phi_d),
                np.linspace(0.0, np.pi / 2, self.n_theta_d), (np.pi / 2) * u * u)


# ---------------------------------------------------------------------------- geometry
def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def rusinkiewicz(i, o):
    """(φd, θh, θd) of direction pairs (…, 3) exactly as ``directions_to_rusinkiewicz`` in
    measured_polarized.cpp (i toward the light, o toward the viewer, n = z)."""
    h = _unit(i + o)
    n = np.zeros_like(h)
    n[..., 2] = 1.0
    b = _unit(np.cross(n, h))
    t = _unit(np.cross(b, h))
    td = np.arccos(np.clip(np.sum(h * i, -1), -1, 1))
    th = np.arccos(np.clip(h[..., 2], -1, 1))
    ip = _unit(i - np.sum(i * h, -1, keepdims=True) * h)
    pd = np.arctan2(np.clip(np.sum(b * ip, -1), -1, 1), np.clip(np.sum(t * ip, -1), -1, 1))
    return pd, th, td


def rusinkiewicz_directions(phi_d, theta_h, theta_d):
    """Inverse of :func:`rusinkiewicz` with φh = 0: (i, o, u), u the unit direction of i − o
    (analytic, so that θd = 0 has its limit). At θh = 0 the limit θh → 0⁺ of b, t is used."""
    phi_d, theta_h, theta_d = np.broadcast_arrays(*(np.asarray(a, np.float64)
                                                    for a in (phi_d, theta_h, theta_d)))
    sh, ch = np.sin(theta_h), np.cos(theta_h)
    z = np.zeros_like(sh)
    h = np.stack([sh, z, ch], -1)
    b = np.stack([z, np.ones_like(sh), z], -1)
    t = np.stack([ch, z, -sh], -1)
    u = np.cos(phi_d)[..., None] * t + np.sin(phi_d)[..., None] * b
    i = np.cos(theta_d)[..., None] * h + np.sin(theta_d)[..., None] * u
    o = np.cos(theta_d)[..., None] * h - np.sin(theta_d)[..., None] * u
    return i, o, u


def table_frames(i, o, u=None):
    """Stokes x-axes (xo of the input beam along −i, xi of the output beam along o) of the
    tabulated matrix, as measured_polarized.cpp builds them (u = unit(i − o), by default from
    the directions)."""
    u = _unit(i - o) if u is None else u
    zo, zi = -i, o
    to = _unit(np.cross(u, zo))
    yo = _unit(np.cross(to, zo))
    xo = np.cross(yo, zo)
    ti = _unit(np.cross(-u, zi))
    yi = _unit(np.cross(ti, zi))
    xi = np.cross(yi, zi)
    return xo, xi


def scatmech_angles(i, o):
    """(θi, θr, φ, s_i, s_r) of the pair in DESIGN §3's convention: k_i = −i, k_r = o, the basis
    s = (−sin a, cos a, 0) with a the beam's azimuth (its own limit at θ = 0)."""
    a_light = np.arctan2(i[..., 1], i[..., 0])
    a_out = np.arctan2(o[..., 1], o[..., 0])
    theta_i = np.arccos(np.clip(i[..., 2], -1, 1))
    theta_r = np.arccos(np.clip(o[..., 2], -1, 1))
    phi = np.mod(a_out - a_light, 2 * np.pi) - np.pi      # wrap(a_out − a_light − π)
    a_in = a_light + np.pi                       # azimuth of the incident propagation vector
    z = np.zeros_like(a_in)
    s_i = np.stack([-np.sin(a_in), np.cos(a_in), z], -1)
    s_r = np.stack([-np.sin(a_out), np.cos(a_out), z], -1)
    return theta_i, theta_r, phi, s_i, s_r


def _rotator(forward, current, target):
    """Mitsuba's ``rotate_stokes_basis``: rotator(θ), θ the angle from current to target,
    positive counter-clockwise about ``forward``."""
    c = np.sum(current * target, -1)
    s = np.sum(forward * np.cross(current, target), -1)
    th = np.arctan2(s, c)
    c2, s2 = np.cos(2 * th), np.sin(2 * th)
    R = np.zeros(th.shape + (4, 4))
    R[..., 0, 0] = R[..., 3, 3] = 1.0
    R[..., 1, 1] = R[..., 2, 2] = c2
    R[..., 1, 2], R[..., 2, 1] = s2, -s2
    return R


def to_mitsuba_frames(F, i, o, in_target, out_target, circular=True):
    """SCATMECH-frame Mueller matrices F (…, 4, 4) for light arriving along −i and leaving
    along o, re-expressed between the Stokes x-axes ``in_target`` (input beam) and
    ``out_target`` (output beam), with Mitsuba's circular sign when ``circular``
    (``mueller::rotate_mueller_basis``: R_out · F · R_inᵀ)."""
    _, _, _, s_i, s_r = scatmech_angles(i, o)
    R_in = _rotator(-i, s_i, in_target)
    R_out = _rotator(o, s_r, out_target)
    T = R_out @ F @ np.swapaxes(R_in, -1, -2)
    return D_CIRCULAR @ T @ D_CIRCULAR if circular else T


def from_mitsuba_frames(T, i, o, in_current, out_current, circular=True):
    """Inverse of :func:`to_mitsuba_frames`: back to SCATMECH (s, p) frames and circular sign."""
    T = D_CIRCULAR @ T @ D_CIRCULAR if circular else T
    _, _, _, s_i, s_r = scatmech_angles(i, o)
    R_in = _rotator(-i, in_current, s_i)
    R_out = _rotator(o, out_current, s_r)
    return R_out @ T @ np.swapaxes(R_in, -1, -2)


# ---------------------------------------------------------------------------- tabulation
def wavelength_nodes(reference_wavelengths):
    """Five increasing integer-nm nodes inside [λ1, λm] (µm in): the rounded reference
    wavelengths where there are ≤ 5 (ends rounded inwards), the largest gaps bisected to fill."""
    ref = np.asarray(reference_wavelengths, np.float64) * 1000.0
    lo, hi = int(np.ceil(ref[0] - 1e-9)), int(np.floor(ref[-1] + 1e-9))
    if hi - lo < N_WAVELENGTHS - 1:
        raise DataError(f"the material's wavelength range [{ref[0]:g}, {ref[-1]:g}] nm is too narrow "
                        f"for Mitsuba's measured_polarized, which needs {N_WAVELENGTHS} distinct "
                        "integer-nm nodes; export it with the DIRSIG format instead")
    if ref.size > N_WAVELENGTHS:
        nodes = [int(v) for v in np.round(np.linspace(lo, hi, N_WAVELENGTHS))]
    else:
        nodes = sorted({lo, hi, *(int(np.clip(np.round(v), lo, hi)) for v in ref[1:-1])})
    while len(nodes) < N_WAVELENGTHS:
        gaps = np.diff(nodes)
        k = int(np.argmax(gaps))
        nodes.insert(k + 1, nodes[k] + int(gaps[k]) // 2)
    return np.asarray(nodes, dtype=np.uint16)


def adapted_wavelength_nodes(material, n_lambda=241, n_pairs=64, seed=0):
    """Five integer-nm nodes chosen for ``material``: the ends of its range, then greedily the
    wavelength where linear interpolation between the nodes chosen so far is worst (relative
    F00 at ``n_pairs`` random direction pairs). A gain curve with structure between the
    reference wavelengths (approaches II/III) is then followed where it matters most; what five
    nodes cannot follow is in the measured tabulation error."""
    ref = np.asarray(material.reference_wavelengths, np.float64) * 1000.0
    wavelength_nodes(material.reference_wavelengths)               # range check
    lo, hi = np.ceil(ref[0] - 1e-9), np.floor(ref[-1] + 1e-9)
    cand = np.unique(np.round(np.concatenate([np.linspace(lo, hi, n_lambda),
                                              np.clip(ref, lo, hi)])).astype(int))
    i, o = random_pairs(n_pairs, np.random.default_rng(seed), np.radians(80.0))
    ti, tr, ph, _, _ = scatmech_angles(i, o)
    f = np.stack([_material_mueller(material, ti, tr, ph, lam / 1000.0)[:, 0, 0] for lam in cand])
    chosen = [0, cand.size - 1]
    while len(chosen) < N_WAVELENGTHS:
        idx = sorted(chosen)
        approx = np.stack([np.interp(cand, cand[idx], f[idx, j]) for j in range(n_pairs)], -1)
        err = np.max(np.abs(approx - f) / np.maximum(np.abs(f), 1e-300), axis=1)
        err[idx] = -1.0
        chosen.append(int(np.argmax(err)))
    return cand[sorted(chosen)].astype(np.uint16)


def _material_mueller(material, theta_i, theta_r, phi, lam_um):
    lam = np.full(np.shape(theta_i), lam_um, dtype=np.float64) if np.ndim(lam_um) == 0 else lam_um
    return np.asarray(material.mueller(np.ravel(theta_i), np.ravel(theta_r), np.ravel(phi),
                                       np.ravel(lam)), dtype=np.float64)


def tabulate(material, grid=MitsubaGrid(), wavelengths_nm=None, fill_theta=_FILL_THETA):
    """The tensor fields of ``material`` on ``grid`` (float32 M in Mitsuba's frames); nodes
    below the horizon hold the value with the polar angles clamped to ``fill_theta``."""
    phi_d, theta_d, theta_h = grid.axes()
    wl = (adapted_wavelength_nodes(material) if wavelengths_nm is None
          else np.asarray(wavelengths_nm, np.uint16))
    P, D_, H = np.meshgrid(phi_d, theta_d, theta_h, indexing="ij")
    i, o, u = rusinkiewicz_directions(P, H, D_)
    # at θd = 90° the two beams are antiparallel and the table frames are 0/0: their limit
    xo, xi = table_frames(*rusinkiewicz_directions(P, H, np.minimum(D_, np.pi / 2 - 1e-6)))
    # below the horizon: the same azimuths with the polar angles clamped (see module docstring)
    ic, oc = _clamp_polar(i, fill_theta), _clamp_polar(o, fill_theta)
    ti, tr, ph, _, _ = scatmech_angles(ic, oc)
    M = np.empty(P.shape + (wl.size, 4, 4), np.float32)
    for k, lam in enumerate(wl):
        F = _material_mueller(material, ti, tr, ph, float(lam) / 1000.0).reshape(P.shape + (4, 4))
        M[..., k, :, :] = to_mitsuba_frames(F, i, o, xo, xi)
    return {"phi_d": phi_d[None].astype(np.float32), "theta_d": theta_d[None].astype(np.float32),
            "theta_h": theta_h[None].astype(np.float32), "wvls": wl, "M": M}


def _clamp_polar(v, limit):
    th = np.minimum(np.arccos(np.clip(v[..., 2], -1, 1)), limit)
    a = np.arctan2(v[..., 1], v[..., 0])
    return np.stack([np.sin(th) * np.cos(a), np.sin(th) * np.sin(a), np.cos(th)], -1)


def _interval(nodes, x):
    """Mitsuba's ``interpolate_weights``: interval index and clipped linear weight."""
    nodes = np.asarray(nodes, np.float64)
    k = np.clip(np.searchsorted(nodes, x, side="left") - 1, 0, nodes.size - 2)
    w = np.clip((x - nodes[k]) / (nodes[k + 1] - nodes[k]), 0.0, 1.0)
    return k, w


def lookup(fields, i, o, wavelength_nm):
    """Mueller matrices (n, 4, 4) in the table's frames at direction pairs (n, 3), as
    measured_polarized looks them up (multilinear over φd, θd, θh, λ)."""
    pd, th, td = rusinkiewicz(i, o)
    axes = [fields["phi_d"][0], fields["theta_d"][0], fields["theta_h"][0],
            fields["wvls"].astype(np.float64)]
    ks, ws = zip(*(_interval(a, x) for a, x in zip(axes, (pd, td, th, np.asarray(wavelength_nm,
                                                                                  np.float64)))))
    M = fields["M"].astype(np.float64)
    out = 0.0
    for corner in np.ndindex(2, 2, 2, 2):
        w = np.prod([wk if c else 1.0 - wk for c, wk in zip(corner, ws)], axis=0)
        out = out + w[..., None, None] * M[tuple(k + c for k, c in zip(ks, corner))]
    return out


def random_pairs(n, rng, max_theta=np.pi / 2):
    """n (i, o) pairs, each uniform in solid angle over the hemisphere up to ``max_theta``."""
    def one():
        mu = rng.uniform(np.cos(max_theta), 1.0, n)
        a = rng.uniform(-np.pi, np.pi, n)
        s = np.sqrt(1 - mu * mu)
        return np.stack([s * np.cos(a), s * np.sin(a), mu], -1)
    return one(), one()


def tabulation_error(material, fields, n=4000, seed=0, max_theta=np.pi / 2):
    """Largest (and 99th-percentile) relative F00 error and absolute normalized-element error of
    the table against ``material.mueller`` at n random direction pairs and wavelengths."""
    rng = np.random.default_rng(seed)
    i, o = random_pairs(n, rng, max_theta)
    wl = fields["wvls"].astype(np.float64)
    lam = rng.uniform(wl[0], wl[-1], n)
    ti, tr, ph, _, _ = scatmech_angles(i, o)
    F = _material_mueller(material, ti, tr, ph, lam / 1000.0)
    xo, xi = table_frames(i, o)
    F_tab = from_mitsuba_frames(lookup(fields, i, o, lam), i, o, xo, xi)
    rel = np.abs(F_tab[:, 0, 0] - F[:, 0, 0]) / np.abs(F[:, 0, 0])
    norm = np.abs(F_tab / F_tab[:, :1, :1] - F / F[:, :1, :1]).reshape(n, 16).max(axis=1)
    worst = int(np.argmax(rel))
    return {"n_points": int(n), "seed": int(seed), "max_theta_deg": float(np.degrees(max_theta)),
            "max_relative_f00": float(rel.max()), "p99_relative_f00": float(np.quantile(rel, 0.99)),
            "median_relative_f00": float(np.median(rel)),
            "max_abs_normalized": float(norm.max()),
            "p99_abs_normalized": float(np.quantile(norm, 0.99)),
            "worst_f00_at": {"theta_i_deg": float(np.degrees(ti[worst])),
                             "theta_r_deg": float(np.degrees(tr[worst])),
                             "phi_deg": float(np.degrees(ph[worst])),
                             "wavelength_nm": float(lam[worst])}}


# ---------------------------------------------------------------------------- file
def write_tensor_file(path, fields, align=8):
    """Write a Mitsuba tensor file (format of ``mitsuba/python/tensor_io.py``), atomically."""
    arrays = {k: np.ascontiguousarray(v) for k, v in fields.items()}
    header = bytearray(b"tensor_file\0" + struct.pack("<BBI", 1, 0, len(arrays)))
    slots = {}
    for k, v in arrays.items():
        if v.dtype not in _DTYPES:
            raise DataError(f"tensor field {k!r} has dtype {v.dtype}, not one Mitsuba reads")
        name = k.encode("utf-8")
        header += struct.pack("<H", len(name)) + name + struct.pack("<HB", v.ndim, _DTYPES[v.dtype])
        slots[k] = len(header)
        header += struct.pack("<Q", 0) + struct.pack("<" + "Q" * v.ndim, *v.shape)
    pos, body = len(header), []
    for k, v in arrays.items():
        pad = (-pos) % align
        body.append(b"\0" * pad)
        pos += pad
        header[slots[k]:slots[k] + 8] = struct.pack("<Q", pos)
        data = v.astype(v.dtype.newbyteorder("<"), copy=False).tobytes(order="C")
        body.append(data)
        pos += len(data)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(bytes(header))
        for chunk in body:
            fh.write(chunk)
    return Path(path)


def read_tensor_file(path):
    """Read a Mitsuba tensor file back (dict of arrays)."""
    raw = Path(path).read_bytes()
    if raw[:12] != b"tensor_file\0" or raw[12:14] != b"\x01\x00":
        raise DataError(f"{str(path)!r} is not a version-1.0 Mitsuba tensor file")
    (count,), pos = struct.unpack_from("<I", raw, 14), 18
    codes = {v: k for k, v in _DTYPES.items()}
    out = {}
    for _ in range(count):
        (ln,) = struct.unpack_from("<H", raw, pos)
        name = raw[pos + 2:pos + 2 + ln].decode("utf-8")
        pos += 2 + ln
        ndim, code, offset = struct.unpack_from("<HBQ", raw, pos)
        pos += 11
        shape = struct.unpack_from("<" + "Q" * ndim, raw, pos)
        pos += 8 * ndim
        dt = codes[code].newbyteorder("<")
        out[name] = np.frombuffer(raw, dt, int(np.prod(shape)), offset).reshape(shape)
    return out


def export_mitsuba(folder, name, material, report, *, grid=MitsubaGrid(), force=False,
                   model_spec=None, n_check=4000, seed=0, version=None, fill_theta=_FILL_THETA):
    """Write ``NAME.pbsdf`` (Mitsuba ``measured_polarized`` tensor file) and its sidecar
    ``NAME.pbsdf.json`` (grid, wavelengths, frames, measured tabulation error, suitability).

    ``material`` is duck-typed: ``reference_wavelengths`` (µm) and
    ``mueller(theta_i, theta_r, phi, wavelength)`` (1-D arrays, radians, µm → (n, 4, 4) sr⁻¹),
    as :class:`pbrdf_fit.spectral.InterpolatedMaterial`. A material failing T1–T3 is refused
    (:class:`~pbrdf_fit.errors.ExportRefused`) unless ``force``; the sidecar records a forced
    export. Both files are written atomically, the sidecar first.
    """
    check_name(name)
    failures = refuse_unless_forced(name, report, force)
    fields = tabulate(material, grid, fill_theta=fill_theta)
    err = tabulation_error(material, fields, n=n_check, seed=seed)
    err_80 = tabulation_error(material, fields, n=n_check, seed=seed + 1,
                              max_theta=np.radians(80.0))
    wl = fields["wvls"].astype(int).tolist()
    ref = np.asarray(material.reference_wavelengths, np.float64)
    sidecar = {
        "name": name, "toolkit_version": version or __version__, "format": "mitsuba3 measured_polarized",
        "file": f"{name}.pbsdf", "model": model_spec, "grid": asdict(grid),
        "theta_h_spacing": "(pi/2) u^2, u uniform", "wavelengths_nm": wl,
        "below_horizon_fill_theta_deg": float(np.degrees(fill_theta)),
        "reference_wavelengths_um": ref.tolist(),
        "outside_wavelength_range": f"Mitsuba holds the end values outside [{wl[0]}, {wl[-1]}] nm "
                                    "(no refusal there): restrict the sensor's band to it",
        "frames": "Mitsuba measured_polarized table frames; circular sign D M D, D = diag(1,1,1,-1)",
        "tabulation_error": err, "tabulation_error_theta_le_80deg": err_80,
        "suitability": report.to_dict(), "forced": bool(failures),
        "failures": [f.name for f in failures],
        "usage": {"type": "measured_polarized", "filename": f"{name}.pbsdf",
                  "variant": "scalar_spectral_polarized"},
    }
    folder = Path(folder)
    paths = {".pbsdf.json": folder / f"{name}.pbsdf.json", ".pbsdf": folder / f"{name}.pbsdf"}
    write_text_atomic(paths[".pbsdf.json"], json.dumps(jsonable(sidecar), indent=1) + "\n")
    write_tensor_file(paths[".pbsdf"], fields)
    return paths
