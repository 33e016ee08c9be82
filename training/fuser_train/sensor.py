"""Structured-light depth sensor model (Kinect-like) on top of the ray caster.

Pinhole camera, x right / y down / z forward; rays on a subsampled pixel grid. Effects:
range window, axial noise growing with depth (sigma = 0.0012 + 0.0019 (z - 0.4)^2, Nguyen et
al. 2012), disparity quantisation, dropped returns at grazing incidence and at depth edges,
flying pixels between foreground and background, per-material and random dropout, and a few
missing blobs (IR interference).
"""
from dataclasses import dataclass

import numpy as np

from .raycast import raycast

_TILE = 16


@dataclass
class DepthSensor:
    width: int = 640
    height: int = 480
    fx: float = 570.0
    fy: float = 570.0
    cx: float = 320.0
    cy: float = 240.0
    stride: int = 4
    offset: tuple = (0, 0)          # first sampled pixel (u, v)
    min_range: float = 0.3
    max_range: float = 5.0
    noise_scale: float = 1.0        # multiplies the axial sigma; 0 disables noise
    baseline: float = 0.075         # projector-camera baseline for disparity quantisation (m)
    subpixel: float = 8.0           # disparity steps per pixel; 0 disables quantisation
    grazing_deg: float = 76.0       # returns start to drop at this incidence angle ...
    grazing_ramp_deg: float = 8.0   # ... and are all gone this many degrees later
    edge_rel: float = 0.04          # depth-edge threshold relative to depth
    edge_drop: float = 0.6          # probability to drop an edge pixel
    flying: float = 0.1             # probability that a kept edge pixel is a flying pixel
    dropout: float = 0.02           # random per-pixel dropout
    blobs: int = 1                  # mean number of missing blobs per frame

    @staticmethod
    def random(rng, stride=None, max_range=None, noise_scale=None):
        """Sensor with randomised intrinsics (fx 570 +-5%) and imperfections."""
        fx = 570.0 * rng.uniform(0.95, 1.05)
        stride = int(rng.integers(3, 5)) if stride is None else int(stride)
        return DepthSensor(
            fx=fx, fy=fx * rng.uniform(0.995, 1.005), cx=320 + rng.uniform(-8, 8), cy=240 + rng.uniform(-6, 6),
            stride=stride, offset=(int(rng.integers(0, stride)), int(rng.integers(0, stride))),
            min_range=rng.uniform(0.3, 0.5), max_range=rng.uniform(3.5, 5.0) if max_range is None else max_range,
            noise_scale=rng.uniform(0.8, 1.3) if noise_scale is None else noise_scale,
            grazing_deg=rng.uniform(72, 80), edge_drop=rng.uniform(0.3, 0.9), flying=rng.uniform(0.0, 0.2),
            dropout=rng.uniform(0.0, 0.06), blobs=float(rng.uniform(0, 2)))

    def pixel_grid(self):
        """Sampled pixel coordinates (rows, cols) of the subsampled image."""
        us = np.arange(self.offset[0], self.width, self.stride, dtype=np.float64)
        vs = np.arange(self.offset[1], self.height, self.stride, dtype=np.float64)
        return np.meshgrid(us, vs)  # (H', W') each

    def sigma(self, z):
        return self.noise_scale * (0.0012 + 0.0019 * (z - 0.4) ** 2)

    def render(self, scene, pose, rng, ideal=False):
        """Simulate one frame from camera pose ``pose`` (camera -> world 4x4).

        Returns points (M, 3) float32 in the camera frame. ``ideal``: exact depth, no dropouts.
        """
        u, v = self.pixel_grid()
        H, W = u.shape
        rays_cam = np.stack([(u - self.cx) / self.fx, (v - self.cy) / self.fy, np.ones_like(u)], axis=-1)
        # cast in 16x16 tiles so each chunk culls against a narrow cone
        tile_id = (np.arange(H)[:, None] // _TILE) * (W // _TILE + 1) + np.arange(W)[None, :] // _TILE
        order = np.argsort(tile_id.reshape(-1), kind="stable")
        flat = rays_cam.reshape(-1, 3)[order]
        unit = flat / np.linalg.norm(flat, axis=1, keepdims=True)
        t, n, mat_drop = raycast(scene, pose[:3, 3], unit @ pose[:3, :3].T, self.max_range + 0.5, chunk=2 * _TILE * _TILE)
        z_flat = t * unit[:, 2]
        cosi_flat = np.abs(np.einsum("ij,ij->i", n, unit @ pose[:3, :3].T))
        z = np.empty(H * W); z[order] = z_flat
        cosi = np.empty(H * W); cosi[order] = cosi_flat
        mdrop = np.empty(H * W); mdrop[order] = mat_drop
        z, cosi, mdrop = z.reshape(H, W), cosi.reshape(H, W), mdrop.reshape(H, W)
        valid = np.isfinite(z) & (z > self.min_range) & (z < self.max_range)
        if not ideal:
            z, valid = self._corrupt(z, cosi, mdrop, valid, rng)
        zk = z[valid]
        return (rays_cam[valid] * zk[:, None]).astype(np.float32)

    def _corrupt(self, z, cosi, mdrop, valid, rng):
        H, W = z.shape
        keep = valid.copy()
        angle = np.degrees(np.arccos(np.clip(cosi, 0, 1)))
        p_graze = np.clip((angle - self.grazing_deg) / self.grazing_ramp_deg, 0, 1)
        keep &= rng.random((H, W)) >= p_graze
        keep &= rng.random((H, W)) >= mdrop
        keep &= rng.random((H, W)) >= self.dropout
        # depth edges: a 4-neighbour is much farther (or missing) -> this pixel is on an edge
        zf = np.where(np.isfinite(z), z, 1e3)
        pad = np.pad(zf, 1, mode="edge")
        neigh = np.stack([pad[:-2, 1:-1], pad[2:, 1:-1], pad[1:-1, :-2], pad[1:-1, 2:]])
        far_neighbour = neigh - zf[None] > self.edge_rel * zf[None] + 0.02
        edge = far_neighbour.any(axis=0) & valid
        keep &= ~(edge & (rng.random((H, W)) < self.edge_drop))
        fly = edge & keep & (rng.random((H, W)) < self.flying)
        if fly.any():
            back = np.where(far_neighbour, neigh, -np.inf).max(axis=0)
            back = np.minimum(back, self.max_range)
            lam = rng.random((H, W))
            with np.errstate(invalid="ignore"):
                z = np.where(fly, z + lam * (back - z), z)
        for _ in range(rng.poisson(self.blobs)):
            cu, cv = rng.uniform(0, W), rng.uniform(0, H)
            ru = rng.uniform(1.0, W / 20)
            rv = ru * rng.uniform(0.5, 2.0)
            uu, vv = np.meshgrid(np.arange(W), np.arange(H))
            keep &= ((uu - cu) / ru) ** 2 + ((vv - cv) / rv) ** 2 > 1
        if self.noise_scale > 0:
            z = z + rng.standard_normal((H, W)) * self.sigma(np.where(np.isfinite(z), z, 0.0))
        if self.subpixel > 0:
            bf = self.baseline * self.fx
            with np.errstate(divide="ignore", invalid="ignore"):
                disp = np.round(bf / z * self.subpixel) / self.subpixel
                z = np.where(disp > 0, bf / disp, np.inf)
        keep &= np.isfinite(z) & (z > self.min_range) & (z < self.max_range)
        return z, keep
