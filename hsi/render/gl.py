"""The pyrender scenes of one `hsi.render.renderer` job (`_GL`): the full render (scene mesh +
bodies) and the fast path (bodies only, composited over the scene rendered once;
`hsi.render.renderer`'s module docstring explains it; its measured error is in README,
"Rendering and export"), with their camera and lights.

pyrender is imported only when a job's scenes are built, never at import time.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING, Any

import numpy as np

from hsi.render.backend import _offscreen
from hsi.render.cameras import BODY_PAD, look_at
from hsi.scoring import body_proxy

if TYPE_CHECKING:
    from hsi.render.config import RenderJob

ZNEAR = 0.05


class _GL:
    """pyrender scenes of one job: `world` (scene mesh + bodies, the full render) and `layer`
    (bodies only, the fast path), with the same camera and lights."""

    def __init__(self, job: RenderJob) -> None:
        import pyrender

        self.job, cfg, k = job, job.cfg, job.track.intrinsics
        self.r = _offscreen(k.width, k.height)
        mesh, keep = job.scene.mesh, job.keep
        faces = mesh.faces[keep]
        rgb = job.scene.vertex_colors[faces].astype(np.float32) / 255  # (F, 3 corners, 3)
        tint = np.isin(np.flatnonzero(keep), job.target_faces)
        s = cfg.colours.target_strength
        rgb[tint] = (1 - s) * rgb[tint] + s * np.asarray(cfg.colours.target, np.float32)
        rgb = _linear(rgb)
        material = pyrender.MetallicRoughnessMaterial(
            baseColorFactor=(1.0, 1.0, 1.0, 1.0), metallicFactor=0.0, roughnessFactor=1.0,
            doubleSided=cfg.double_sided)
        prim = pyrender.Primitive(  # unshared corners: flat shading and per-face tint
            positions=mesh.vertices[faces].reshape(-1, 3).astype(np.float32),
            normals=np.repeat(mesh.face_normals[keep], 3, axis=0).astype(np.float32),
            color_0=np.concatenate([rgb.reshape(-1, 3), np.ones((rgb.size // 3, 1))], 1),
            material=material, mode=4)
        far = np.linalg.norm(job.track.poses[:, None, :3, 3] - _corners(job.bounds)[None], axis=-1)
        zfar = far.max() + 1.0
        self.camera = pyrender.IntrinsicsCamera(k.fx, k.fy, k.cx, k.cy, ZNEAR, zfar)
        self.layer_camera = pyrender.IntrinsicsCamera(k.fx, k.fy, k.cx, k.cy, ZNEAR, zfar)
        a = cfg.ambient
        self.world = pyrender.Scene(bg_color=(*cfg.colours.background, 1.0), ambient_light=(a,) * 3)
        self.layer = pyrender.Scene(bg_color=(0, 0, 0, 0), ambient_light=(a,) * 3)
        self.world.add(pyrender.Mesh([prim]))
        rot = job.track.pose(0)[:3, :3]  # lights fixed to the first view (left-up-behind key)
        for s_ in (self.world, self.layer):
            for d, power in (((-0.5, 0.9, 0.6), cfg.key_light), ((0.8, 0.1, 0.6), cfg.fill_light)):
                if power > 0:
                    s_.add(pyrender.DirectionalLight(intensity=power), pose=_light_pose(rot @ d))
        self.cams = [s_.add(c, pose=job.track.pose(0))
                     for s_, c in ((self.world, self.camera), (self.layer, self.layer_camera))]
        self.materials = [pyrender.MetallicRoughnessMaterial(
            baseColorFactor=(*_linear(c), 1.0), metallicFactor=0.0, roughnessFactor=0.6)
            for c in (cfg.colours.body, cfg.colours.gt_body)]
        self.background: tuple[np.ndarray, np.ndarray] | None = None
        self.pool, self.pending = ThreadPoolExecutor(1), {}

    def _build(self, t: int) -> list[Any]:
        import pyrender

        sections = self.job.cfg.body_sections
        return [pyrender.Mesh.from_trimesh(body_proxy.body_mesh(m[t], sections=sections),
                                           material=self.materials[min(i, 1)])
                for i, m in enumerate(self.job.joints)]

    def _bodies(self, scene: Any, t: int) -> list[Any]:
        """Add frame `t`'s bodies to `scene`; their meshes are built one frame ahead on a worker
        thread (trimesh work overlaps with GL, which releases the GIL), uploaded here."""
        future = self.pending.pop(t, None) or self.pool.submit(self._build, t)
        if t + 1 < len(self.job.joints[0]):
            self.pending[t + 1] = self.pool.submit(self._build, t + 1)
        return [scene.add(mesh) for mesh in future.result()]

    def full(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """Colour `(H, W, 3)` uint8 and depth `(H, W)` (m; 0 = nothing) of frame `t`."""
        self.world.set_pose(self.cams[0], self.job.track.pose(t))
        nodes = self._bodies(self.world, t)
        try:
            colour, depth = self.r.render(self.world)
        finally:
            for n in nodes:
                self.world.remove_node(n)
        return colour, depth

    def _crops(self) -> tuple[np.ndarray, tuple[int, int]]:
        """Top-left pixel `(T, 2)` of a fixed-size window `(w, h)` that holds every body of each
        frame: the fast path renders only that window (same pixels, shifted principal point)."""
        k, track = self.job.track.intrinsics, self.job.track
        uv, z = track.project(np.concatenate(self.job.joints, axis=1), 0)  # (T, J, 2), (T, J)
        if (z <= ZNEAR + BODY_PAD).any():  # a body at or behind the camera: no window
            return np.zeros((len(z), 2), int), (k.width, k.height)
        r = k.fx * BODY_PAD / (z - BODY_PAD) + 2  # pixel reach of the capsules beyond a joint
        lo = np.floor((uv - r[..., None]).min(1)).astype(int)
        hi = np.ceil((uv + r[..., None]).max(1)).astype(int)
        lo, hi = np.maximum(lo, 0), np.minimum(hi, [k.width, k.height])
        size = np.clip((hi - lo).max(0), 1, [k.width, k.height])
        return np.clip(lo, 0, [k.width, k.height] - size), (int(size[0]), int(size[1]))

    def fast(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """As `full`, by compositing the bodies over the scene rendered once."""
        from pyrender import RenderFlags

        if self.background is None:
            self.background = self.r.render(self.world)
            self.origins, (self.r.viewport_width, self.r.viewport_height) = self._crops()
        bg, bg_depth = self.background
        (u0, v0), k = self.origins[t], self.job.track.intrinsics
        self.layer_camera.cx, self.layer_camera.cy = k.cx - u0, k.cy - v0
        nodes = self._bodies(self.layer, t)
        try:
            rgba, depth = self.r.render(self.layer, flags=RenderFlags.RGBA)
        finally:
            for n in nodes:
                self.layer.remove_node(n)
        win = np.s_[v0:v0 + rgba.shape[0], u0:u0 + rgba.shape[1]]
        under, under_depth = bg[win], bg_depth[win]
        if rgba.shape[-1] == 4:
            alpha = rgba[..., 3:].astype(np.float32) / 255
        else:  # OSMesa reads RGB from a single-sampled buffer: coverage is all or nothing
            alpha = (depth > 0)[..., None].astype(np.float32)
            rgba = rgba * alpha
        # a pixel the body covers (alpha > 0) is in front unless the scene is nearer; where the
        # resolved depth missed the body (an edge sample), keep it in front
        front = (alpha[..., 0] > 0) & ((depth == 0) | (under_depth == 0) | (depth < under_depth))
        mixed = rgba[..., :3] + (1 - alpha) * under  # the colour is premultiplied by coverage
        out, out_depth = bg.copy(), bg_depth.copy()
        out[win][front] = np.clip(mixed[front] + 0.5, 0, 255).astype(np.uint8)
        out_depth[win] = np.where(front & (depth > 0), depth, under_depth)
        return out, out_depth

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)
        self.r.delete()


def _linear(c: Any) -> Any:
    """sRGB in [0, 1] to linear: pyrender lights in linear space and gamma-encodes its output
    (x ** (1 / 2.2)), so colours given as seen (vertex colours, the config's) are decoded first."""
    return np.asarray(c, np.float32) ** 2.2


def _light_pose(towards_light: np.ndarray) -> np.ndarray:
    d = np.asarray(towards_light, float)
    up = (0, 1, 0) if abs(d[2]) > 0.99 * np.linalg.norm(d) else (0, 0, 1)
    return look_at(d, np.zeros(3), up)  # a directional light shines along its -z


def _corners(bounds: np.ndarray) -> np.ndarray:
    (x0, y0, z0), (x1, y1, z1) = bounds
    return np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)])
