"""Makes the gray 400x300 photographs of assets/photos/ from scikit-image's
bundled sample images (run once, by hand, in a throwaway venv:
`python3 -m venv /tmp/photovenv && /tmp/photovenv/bin/pip install scikit-image`;
CI never runs it). Each image is converted to gray (ITU-R 601 luma),
cropped to 4:3 and downscaled with anti-aliasing to 400x300."""
import os
import numpy as np
import skimage.data as d
from skimage.color import rgb2gray
from skimage.io import imsave
from skimage.transform import resize

OUT = os.path.dirname(os.path.abspath(__file__))
# name: (loader, crop (row0, col0, rows, cols) of the original, 4:3)
PHOTOS = {
    "camera": (d.camera, (64, 0, 384, 512)),
    "astronaut": (d.astronaut, (0, 0, 384, 512)),
    "coffee": (d.coffee, (0, 33, 400, 533)),
    "chelsea": (d.chelsea, (0, 25, 300, 400)),
    "rocket": (d.rocket, (0, 35, 427, 569)),
}
for name, (load, (r0, c0, h, w)) in PHOTOS.items():
    img = load()
    g = rgb2gray(img) if img.ndim == 3 else img / 255.0
    g = g[r0:r0 + h, c0:c0 + w]
    g = resize(g, (300, 400), anti_aliasing=True) if g.shape != (300, 400) else g
    imsave(os.path.join(OUT, f"{name}.png"), np.clip(np.round(g * 255), 0, 255).astype(np.uint8))
    print(name, g.shape)
