"""Write the scene's table textures (``assets/textures/table_*.png``) from fixed seeds.

The table materials in ``assets/scene.xml`` name these files; the randomization
(:mod:`grasp_env.randomization`) switches the table between them. Rerun after changing
a recipe here::

    python tools/make_textures.py
"""

from __future__ import annotations

import cv2

from grasp_env.objects.visuals import laminate_texture, wood_texture
from grasp_env.paths import asset_path
from grasp_env.util.files import write_atomically

SIZE = 512  # px over one metre of table (texuniform): 2 mm a pixel, near the Kinect's 1.5 mm

TEXTURES = {
    "table_wood_light": lambda: wood_texture((0.78, 0.64, 0.47), (0.58, 0.43, 0.28), SIZE, 1, 34),
    "table_wood_dark": lambda: wood_texture((0.50, 0.34, 0.22), (0.32, 0.20, 0.12), SIZE, 2, 26),
    "table_laminate_grey": lambda: laminate_texture((0.62, 0.63, 0.64), SIZE // 2, 3),
    "table_laminate_white": lambda: laminate_texture((0.88, 0.88, 0.86), SIZE // 2, 4),
}


def main() -> None:
    for name, make in TEXTURES.items():
        image = make()
        _, png = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        path = write_atomically(asset_path("textures", f"{name}.png"), png.tobytes())
        print(f"{path}: {image.shape[1]}x{image.shape[0]}, {len(png) / 1e3:.0f} kB")


if __name__ == "__main__":
    main()
