# msq edit: text-based editing (msq.tasks.edit; msq.tasks.cli.EditConfig). Needs a bundle
# trained with task "edit" (source-motion condition).
source: ???         # .npz or .bvh motion; resampled to the tokenizer's fps
text: ???           # the edit, e.g. "raise the left arm higher"
fps: null           # the source's frame rate when its file stores none
steps: 1            # the paper predicts the edit in one iteration
cfg: 1.0
checkpoint: checkpoints/msq-edit  # edit bundle (msq train-transformer task=edit)
text_model: null    # text-encoder folder; null = the bundle's (MiniLM by default)
out: ???            # output Motion NPZ
video: null         # optional MP4 of the result (msq.skeleton_video)
temperature: 1.0
top_k: null         # sample among the k most likely codes; null = all
seed: 0
precision: fp32     # fp32 | bf16 (bfloat16 autocast: faster on CPUs with bf16 units, ids not bit-exact)
cleanup: false      # foot contact cleanup on the output (msq.foot_cleanup; configs/cleanup/feet.yaml)
remask: 1.0         # fraction of the source's tokens redrawn, the rest kept (1 = predict all)
residual: false     # true: source + what the edit changed (the tokenizer's error of the rest stays out)
