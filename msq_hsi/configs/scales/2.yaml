# Two scales (DESIGN.md "Scales", the paper's Table A1): the pelvis trajectory, then the whole body.
# Each scale lists every body part it covers (scales are cumulative: each includes the previous
# one's parts); ref_tokens is its token count for a ref_frames window (ref_frames / downsample =
# 49 latent steps). Other window lengths scale the counts in proportion (msq.scales).
name: "2"
ref_frames: 196
downsample: 4
scales:
  - parts: [pelvis]
    ref_tokens: 16
  - parts: [pelvis, torso, legs, arms, head]
    ref_tokens: 49
