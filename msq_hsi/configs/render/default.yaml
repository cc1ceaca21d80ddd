# Rendering options (hydra group `render`; schema hsi.render.renderer.RenderConfig). `hsi render` uses this
# file as its config; other commands include it with `defaults: [{render: default}]` and override
# `render.width=...`. Command keys of `hsi render` (not in this file): motion, scene, out,
# sheet (a contact-sheet PNG), target, gt, text. Example:
#   hsi render motion=outputs/sit.npz scene=demo:living_room camera=threequarter out=sit.mp4
width: 640                # image width (px)
height: 480               # image height (px)
fps: null                 # output frame rate; null = the motion's own (else resampled to it)
camera: threequarter      # threequarter | topdown | follow | pose
yfov_deg: 45.0            # vertical field of view
margin: 0.05              # fitted cameras keep the body this fraction of the image off the edges
azimuth_deg: null         # view direction about z from +x; null = 35 deg off the body's facing
elevation_deg: null       # above the horizontal; null = 35 (threequarter) / 25 (follow)
follow_smoothing_s: 0.5   # follow camera: Gaussian smoothing of the pelvis track (seconds)
pose: null                # camera=pose: 16 numbers, camera-to-world, OpenGL axes (looks along -z)
eye: null                 # camera=pose without `pose`: [x, y, z] ...
look_at: null             # ... looking at [x, y, z] ...
up: [0.0, 0.0, 1.0]       # ... with this image-up direction
backend: auto             # auto (egl, then osmesa) | egl | osmesa; PYOPENGL_PLATFORM wins if set
fast: true                # static camera: render the scene once, composite the body by depth
cutaway: true             # hide ceilings and the walls between the camera and the motion
double_sided: false       # draw back faces of the scene too (for meshes with broken winding)
body_sections: 12         # capsule tessellation of the body (hsi.scoring.body_proxy.body_mesh); 16 is smoother
skeleton: false           # joint-bone lines over the body
trail: true               # the pelvis path so far
caption: true             # the motion's text in a band at the bottom
timestamp: true           # "t = 1.23 s" at the top left
# lighting: no shadows, so the body never changes how the scene looks and compositing is exact
ambient: 0.35             # ambient light (fraction of the base colour)
key_light: 2.6            # directional light from above-left behind the camera
fill_light: 1.0           # weaker directional light from the right
colours:
  background: [1.0, 1.0, 1.0]  # where nothing is drawn
  body: [0.90, 0.45, 0.20]        # generated motion
  gt_body: [0.25, 0.50, 0.90]     # ground truth, drawn beside it
  target: [1.0, 0.80, 0.05]       # tint of the target object's faces ...
  target_strength: 0.55           # ... mixed in this much
  trail: [0.80, 0.15, 0.10]  # pelvis trail of the motion
  gt_trail: [0.15, 0.30, 0.80]  # ... and of the ground truth
  skeleton: [0.10, 0.10, 0.10]  # skeleton lines (skeleton=true)
  caption_text: [1.0, 1.0, 1.0]  # caption letters
  caption_band: [0.0, 0.0, 0.0, 0.55]  # band behind the caption (RGBA)
