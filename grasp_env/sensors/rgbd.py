"""The Kinect's RGB and clean metric depth from one render where that is exact.

``mujoco.Renderer`` renders the scene twice for an RGB-D frame: once for the colours, once
more (flat colours, ``mjRND_SEGMENT``) for the depth buffer. Where every geom drawn is opaque
the colour render's depth buffer is the same, value for value (transparent geoms are drawn
without writing depth, so the two passes differ there): :func:`render_rgbd` then reads both
buffers from one render, and falls back to the two passes otherwise. The depth is converted
to metres exactly as ``mujoco.Renderer.render`` does in depth mode.
"""

from __future__ import annotations

import mujoco
import numpy as np


def drawn_geoms_opaque(scene: mujoco.MjvScene) -> bool:
    """Whether every geom of the updated ``scene`` is drawn opaque (the one-pass condition)."""
    return not any(geom.transparent or geom.rgba[3] < 1.0 for geom in scene.geoms[:scene.ngeom])


def render_rgbd(renderer: mujoco.Renderer, data: mujoco.MjData,
                camera: int) -> tuple[np.ndarray, np.ndarray]:
    """``camera``'s ``(H, W, 3)`` uint8 colours and ``(H, W)`` float32 planar depth in metres,
    the values of ``renderer.render()`` and of it in depth mode."""
    renderer.update_scene(data, camera=camera)
    scene = renderer.scene
    if scene.camera[0].orthographic or not drawn_geoms_opaque(scene):
        rgb = renderer.render()
        renderer.enable_depth_rendering()
        depth = renderer.render()
        renderer.disable_depth_rendering()
        return rgb, depth
    rgb = np.empty((renderer.height, renderer.width, 3), np.uint8)
    ndc = np.empty((renderer.height, renderer.width), np.float32)
    context, rect = renderer._mjr_context, renderer._rect  # noqa: SLF001 - its own buffers
    if renderer._gl_context:  # noqa: SLF001
        renderer._gl_context.make_current()  # noqa: SLF001
    mujoco.mjr_render(rect, scene, context)
    mujoco.mjr_readPixels(rgb, ndc, rect, context)
    return np.flipud(rgb).copy(), np.flipud(metric_depth(ndc, renderer.model)).copy()


def metric_depth(ndc: np.ndarray, model: mujoco.MjModel) -> np.ndarray:
    """A perspective camera's depth buffer (reversed Z) in metres, computed as
    ``mujoco.Renderer.render`` does (float32 constants, float64 arithmetic)."""
    extent = model.stat.extent
    znear = np.float32(model.vis.map.znear * extent)
    zfar = np.float32(model.vis.map.zfar * extent)
    c_coef = -(zfar + znear) / (zfar - znear)
    d_coef = -(np.float32(2) * zfar * znear) / (zfar - znear)
    c_coef = np.float32(-0.5) * c_coef - np.float32(0.5)
    d_coef = np.float32(-0.5) * d_coef
    return (d_coef / (ndc.astype(np.float64) + c_coef)).astype(np.float32)
