# @package _global_
# python -m affordance.train (typed by affordance.train.TrainConfig): the stage-1 model on cached
# crops (python -m affordance.train build ...). Every run is resumable (out/ckpt).
data: outputs/affordance/crops/train    # cached training crops (jittered)
heldout: outputs/affordance/crops/val   # cached held-out crops (centred); null = none
data_limit: null          # first N crops only (tests)
text_model: null          # text-encoder folder; null = MiniLM
out: outputs/affordance/run
steps: 3000
batch_size: 8             # crops per step
lr: 1.0e-3
min_lr: 2.0e-5
warmup: 100
weight_decay: 0.01
grad_clip: 1.0
rewrite_share: 0.5        # share of steps a crop is shown with afford-motion's templated rewrite
seed: 0
threads: 0                # torch threads; 0 = torch's default
log_every: 20
eval_every: 250
eval_limit: 128           # held-out crops evaluated during training
save_every: 250           # checkpoint (out/ckpt) + model (out/latest; out/final when complete)
max_minutes: 0.0          # wall budget; 0 = none
stop_at: 0
resume: true
progress: true
model:                    # affordance.model.AffordanceConfig
  width1: 48
  width2: 128
  point_width: 32
  heads: 4
  layers: 2
  text_dim: 384
  semantic: true          # NYU40 point labels as input features
  label_dim: 16
  objective: regression   # regression | diffusion
  diffusion_steps: 100
  sample_steps: 10
  dropout: 0.0
  text_drop: 0.1          # 1.0 trains the text-blind baseline
