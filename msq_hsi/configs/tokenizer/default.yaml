# The MSQ tokenizer (hydra group `tokenizer`; typed by msq.tokenizer.TokenizerConfig).
# Defaults are sized for CPU training (about 0.9 M parameters, a 4 MB checkpoint).
representation: h3d263   # h3d263 (text-to-motion, 20 fps) | joints66 (scenes, 30 fps)
fps: null                # frame rate of the features; null = 20 for h3d263, 30 for joints66
scales: "6"              # scale preset (configs/scales): "2" | "4" | "6" | "8" or a YAML path
width: 64                # conv channels of each per-scale encoder and of the decoder
depth: 2                 # dilated residual blocks per resolution
dilation_growth: 3       # dilations 1, 3, 9, ... (reversed in the decoder)
down_t: 2                # stride-2 stages; 2**down_t must equal the preset's downsample (4)
latent_dim: 32           # width d of z_s and f_s (FSQ projects d -> len(levels) and back)
levels: [8, 5, 5, 5]     # FSQ levels of every scale: 1000 codes (msq.fsq.LEVEL_PRESETS for others)
scale_levels: null       # or one level list per scale, e.g. [[8,5,5,5], ..., [8,8,8,5,5,5]]
recon_loss: l1           # l1 (Eq. 1) | smooth_l1 (Huber, beta 1)
commit_weight: 0.1       # weight of the two latent terms of Eq. 1
partial_weight: 0.0      # > 0: D(f_s) must reconstruct scale s's channels, for each s < S
velocity_weight: 0.0     # > 0: L1 on frame-to-frame feature differences
root_weight: 1.0         # weight of the pelvis-owned channels in rec (h3d263: root velocities, height)
drift_weight: 0.0        # > 0: L1 on the running sum over time of the error in the channels decode
                         # integrates (h3d263: yaw and xz root velocities; radians and metres)
root_relative: false     # joints66 only: the model learns the pelvis trajectory and the other joints
                         # relative to the pelvis (exact; encode/decode stay in raw features)
