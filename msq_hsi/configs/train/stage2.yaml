# @package _global_
# python -m hsi.stage2.train (typed by hsi.stage2.train.TrainConfig): stage 2 in scenes, the
# masked transformer conditioned on text and affordance tokens. Resumable (out/ckpt).
init: checkpoints/msq-t2m            # text-to-motion bundle it starts from (tokenizer frozen)
dataset: outputs/synth200            # the dataset the crops were built from (motions, splits)
format: auto                         # synth | afford_motion | humanise | auto
data: outputs/stage2/crops/train     # cached crops: python -m hsi.synth.crops
heldout: outputs/stage2/crops/val    # null = none
affordance: checkpoints/affordance   # stage 1, for the predicted maps
predicted_share: 0.25     # share of samples shown stage 1's map instead of the ground truth
text_drop: 0.1            # the text dropped alone (guidance on the scene)
scene_drop: 0.1           # the scene dropped alone (guidance on the text)
data_limit: null          # first N crops only (tests)
out: outputs/stage2/run
steps: 3000
batch_size: 16            # pairs per step
lr: 2.0e-4
min_lr: 1.0e-5
warmup: 100
weight_decay: 0.01
grad_clip: 1.0
length_weight: 0.1        # weight of the length estimator's loss
seed: 0
threads: 0                # torch threads; 0 = torch's default
log_every: 20
eval_every: 250
eval_limit: 256           # held-out pairs evaluated
save_every: 250           # checkpoint (out/ckpt) + bundle (out/latest; out/final when complete)
max_minutes: 0.0
stop_at: 0
resume: true
progress: true
tokens:                   # affordance.tokens.TokensConfig: the scene encoder
  width1: 64
  dim: 128                # token width (the transformer's scene_dim)
