# The masked transformer of stage 2 (hydra group `transformer`; typed by
# msq.transformer.TransformerConfig). Default sized for CPU training and sampling (2.5 M
# parameters: the smallest of the three below, the one that meets the sampling targets of
# tools/bench_sampling.py on 2 cores by CPU time).
# Measured s/step, batch 32 of 196-frame motions (210 motion tokens + text), 1 thread, AdamW,
# on the shared 2-core box under load (load average ~8, so an idle core is faster):
#   width 256 depth 4: 6.5 M params, 12.4 s/step | width 192 depth 4: 4.3 M, 7.3 s/step
#   width 128 depth 4: 2.5 M params,  3.7 s/step
codebook_sizes: [1000, 1000, 1000, 1000, 1000, 1000]  # K_s per scale (the tokenizer's codebooks)
width: 128               # model width (192 trains ~2x slower on CPU, 256 ~3.4x)
depth: 4                 # transformer blocks
heads: 4                 # attention heads (width must divide)
ff_mult: 4               # feed-forward hidden = ff_mult * width
dropout: 0.1             # dropout of the transformer layers
text_dim: 384            # msq.text embedding width: 384 MiniLM (default), 512 CLIP ViT-B/32
text_words: true         # attend to word tokens as well as the sentence embedding
scene_dim: 0             # scene condition token width (0 = text-only model)
source_motion: false     # take a source motion's ids as condition (text-based editing)
position: sinusoidal     # time embedding: sinusoidal | learned (linear interpolation of a table)
max_steps: 64            # longest window in latent steps (64 x 4 = 256 frames)
cond_drop: 0.1           # condition dropout for classifier-free guidance
