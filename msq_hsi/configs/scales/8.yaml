# Eight scales (DESIGN.md "Scales", the paper's Table A1): the six-scale preset with its last
# (whole-body, full-rate) scale repeated twice more. Each scale lists every body part it covers
# (scales are cumulative); ref_tokens is its token count for a ref_frames window (ref_frames /
# downsample = 49 latent steps). Other lengths scale in proportion (msq.scales).
name: "8"
ref_frames: 196
downsample: 4
scales:
  - parts: [pelvis]
    ref_tokens: 16
  - parts: [pelvis, torso]
    ref_tokens: 24
  - parts: [pelvis, torso, legs]
    ref_tokens: 32
  - parts: [pelvis, torso, legs, arms]
    ref_tokens: 40
  - parts: [pelvis, torso, legs, arms, head]
    ref_tokens: 49
  - parts: [pelvis, torso, legs, arms, head]
    ref_tokens: 49
  - parts: [pelvis, torso, legs, arms, head]
    ref_tokens: 49
  - parts: [pelvis, torso, legs, arms, head]
    ref_tokens: 49
