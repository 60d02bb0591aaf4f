"""Renders a sphere and a plane of a fitted retroreflective material with
Mitsuba 3, lit by a small light beside the camera (as a car's headlights
light a road sign), and writes docs/images/mitsuba-retro.png.

    python crates/ratbrdf-py/examples/render_retro.py [model.json] [out.png]

Without a model it fits the bundled data (retro half, dt 1.5) first. Needs
`pip install mitsuba`; runs in the scalar_rgb variant (about a minute and a half).
"""

import sys
import time
from pathlib import Path

import mitsuba as mi

mi.set_variant("scalar_rgb")

import ratbrdf  # noqa: E402
import ratbrdf.mitsuba  # noqa: E402,F401

root = Path(__file__).resolve().parents[3]
model = Path(sys.argv[1]) if len(sys.argv) > 1 else None
out = Path(sys.argv[2]) if len(sys.argv) > 2 else root / "docs" / "images" / "mitsuba-retro.png"
if model is None:
    model = out.with_suffix(".json")
    ratbrdf.fit(str(root / "data" / "retro-3M-jaune.dat"), retro_half=True, dt=1.5).model.save(model)

cam = [0.0, -4.0, 1.6]
tape = {"type": "ratbrdf", "filename": str(model)}
scene = mi.load_dict({
    "type": "scene",
    "integrator": {"type": "path", "max_depth": 2},
    "sensor": {
        "type": "perspective",
        "fov": 40,
        "to_world": mi.ScalarTransform4f().look_at(origin=cam, target=[0, 0, 0.45], up=[0, 0, 1]),
        "film": {"type": "hdrfilm", "width": 240, "height": 160, "pixel_format": "rgb"},
        "sampler": {"type": "independent", "sample_count": 32},
    },
    "sphere": {"type": "sphere", "center": [-0.7, 0.3, 0.6], "radius": 0.6, "bsdf": tape},
    "plane": {
        "type": "rectangle",
        "to_world": mi.ScalarTransform4f().translate([0.75, 0.4, 0.6]) @ mi.ScalarTransform4f().rotate([1, 0, 0], 80)
        @ mi.ScalarTransform4f().scale([0.55, 0.55, 1.0]),
        "bsdf": tape,
    },
    "floor": {
        "type": "rectangle",
        "to_world": mi.ScalarTransform4f().scale([6.0, 6.0, 1.0]),
        "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.15}},
    },
    # A small light just above the camera: the retro lobe sends it back.
    "light": {"type": "point", "position": [0.15, -4.0, 1.9], "intensity": {"type": "rgb", "value": 6.0}},
})
t = time.time()
img = mi.render(scene)
mi.util.write_bitmap(str(out), img)
print(f"{out} written ({time.time() - t:.1f} s)")
