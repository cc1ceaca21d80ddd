# @package _global_
# msq train-tokenizer (typed by msq.train.train_tokenizer.TrainConfig); key=value overrides, e.g.
#   msq train-tokenizer data=outputs/corpus/train out=outputs/tok steps=2000 representation=joints66
defaults:
  - /tokenizer@tokenizer: default
  - _self_

data: outputs/corpus/train        # tools/make_motion_corpus.py folder (or a features NPZ); null = none
heldout: outputs/corpus/heldout   # disjoint seed range, for the held-out loss and MPJPE
data_limit: null                  # first N files only (tests, smoke runs)
cmu: default                      # CMU BVH folder; "default" = ../shared/data/cmu beside the repo; null = none
cmu_train: ["01_01", "131_01", "140_09", "74_12"]  # real CMU takes trained on (names under cmu/)
cmu_heldout: ["131_02", "19_14"]      # never trained on; evaluated as real held-out takes
humanml3d: null                   # a HumanML3D folder (train split) when you have one
representation: null              # shortcut for tokenizer.representation (h3d263 | joints66)
out: outputs/train_tokenizer      # the run's folder: ckpt/ (resume), final/ (finished), latest/, metrics.csv, curves.png
steps: 2000                       # optimizer steps of the whole run (>= 1)
batch_size: 32                    # per process
window: 64                        # frames per training window
stride: 32                        # frames between the starts of consecutive windows
lr: 1.0e-4                        # max lr after warm-up (the issue's default)
min_lr: 1.0e-5                    # cosine floor at `steps`
warmup: 100                       # linear lr warm-up steps
weight_decay: 0.0                 # AdamW weight decay
betas: [0.9, 0.99]                # AdamW betas
grad_clip: 1.0                    # max gradient norm; 0 = no clipping
ema: 0.0                          # EMA decay of the weights (e.g. 0.999); 0 = off
std_floor: 0.01                   # normalisation std floor (near-constant channels)
seed: 0                           # seed of the weights, the data order and the masking
threads: 0                        # torch threads per process; 0 = torch's default
log_every: 10                     # a metrics.csv row every N steps
eval_every: 200                   # held-out recon loss every N steps; 0 = never
save_every: 200                   # exact-resume checkpoint every N steps (out/ckpt)
max_minutes: 0.0                  # wall budget; the run stops and saves after it; 0 = none
stop_at: 0                        # stop (and save) after this step, lr schedule unchanged; 0 = steps
resume: true                      # continue from out/ckpt when present
progress: true                    # tqdm bar (else a printed line per logged step)
init: null                        # a tokenizer folder to fine-tune (its weights and normalisation)
finetune: all                     # with init: all | decoder (encoders and FSQ frozen: ids unchanged)
frozen_scales: 0                  # with init: the first K scales' encoders and FSQ frozen (their ids unchanged)
loss_weights: {}                  # with init: loss weights to change, e.g. {drift_weight: 20.0}
