# @package _global_
# python -m msq.eval.train_evaluator (typed by msq.eval.train_evaluator.EvalTrainConfig); key=value overrides, e.g.
#   python -m msq.eval.train_evaluator data=outputs/captions/train heldout=outputs/captions/heldout \
#       out=checkpoints/msq-eval ckpt=outputs/eval_ckpt threads=1 max_minutes=15
data: outputs/captions/train      # Motion NPZ folder; `text` = captions, one a line, first canonical
heldout: outputs/captions/heldout # held-out folder for R-precision during training; null = none
data_limit: null                  # first N files only (tests, smoke runs)
text_model: null                  # TextEncoder folder; null = the MiniLM default (384-d)
out: outputs/train_eval           # the evaluator (model.safetensors + config.json) and metrics.csv
ckpt: null                        # exact-resume folder; null = out/ckpt
max_frames: 196                   # crop length in frames at 20 fps (HumanML3D's 9.8 s maximum)
steps: 3000                       # optimizer steps of the whole run (>= 1)
batch_size: 64                    # InfoNCE negatives per step = batch_size - 1
lr: 5.0e-4                        # max lr after warm-up
min_lr: 2.0e-5                    # cosine floor at `steps`
warmup: 100                       # linear lr warm-up steps
weight_decay: 0.01                # AdamW weight decay
grad_clip: 1.0                    # max gradient norm; 0 = no clipping
seed: 0                           # seed of the weights and the data order
threads: 0                        # torch threads; 0 = torch's default
log_every: 10                     # a metrics.csv row every N steps
eval_every: 200                   # held-out R-precision every N steps; 0 = never
eval_repeats: 5                   # shuffles averaged in that R-precision
save_every: 200                   # exact-resume checkpoint every N steps
max_minutes: 0.0                  # wall budget from the start (data prep included); 0 = none
resume: true                      # continue from out/ckpt when present
model:
  feature_dim: 263                # h3d263
  fps: 20.0                       # frame rate of the motion features
  text_dim: 384                   # overwritten by the text encoder's width at train time
  width: 128                      # conv channels of the motion encoder
  blocks: 4                       # residual conv blocks
  downsample_blocks: 2            # the first N blocks halve the time axis
  kernel: 5                       # temporal kernel size of the conv blocks
  text_hidden: 384                # hidden width of the text MLP
  embed_dim: 256                  # joint embedding space (L2-normalised)
  dropout: 0.1                    # dropout of both encoders
  temperature: 0.1                # InfoNCE tau (TMR)
  filter_threshold: 0.95          # TMR-style: negatives with captions this similar are dropped
  std_floor: 0.01                 # normalisation std floor
  mean: []                        # filled from the training set
  std: []                         # filled from the training set (normalisation std)
