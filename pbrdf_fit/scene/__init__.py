"""Check scenes that simulate only the effects they ask for (DESIGN §8; paper Fig. 3, 5–7).

Public names::

    spec = scene_spec_from_dict({"name": "vdhr", "effects": ["sky"], "wavelengths_um": [0.55]})
    spec = load_scene_spec("scene.yaml")
    images = render((model, params), spec)          # or an InterpolatedMaterial
    images.self_image                               # mirror_sphere + sky: the sphere's image in
                                                    # the mirror (iterations, accuracy), else None
    shared = as_scene_material((model, params), spec.wavelengths_um)   # reuses its θ tables
    curve = virtual_dhr_curve(images)               # binned DHR(θv) read off the sphere
    paths = write_scene(images, "out/scene")        # PNGs + .npy + scene.json, atomically
    rgb, clipped = to_srgb(images)                   # spectral S0 → sRGB (display-clipped)
    panels = figure3_panel({"I": m1, "II": m2, "III": m3}, spec)
"""

from .colour import figure3_panel, to_srgb
from .images import write_scene
from .material import SceneMaterial, as_scene_material
from .render import SceneImages, VirtualDHRCurve, render, virtual_dhr_curve
from .spec import SceneSpec, load_scene_spec, scene_spec_from_dict

__all__ = ["SceneSpec", "scene_spec_from_dict", "load_scene_spec", "render", "SceneImages",
           "virtual_dhr_curve", "VirtualDHRCurve", "write_scene", "to_srgb", "figure3_panel",
           "SceneMaterial", "as_scene_material"]
