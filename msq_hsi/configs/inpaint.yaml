# msq inpaint: regenerate part of a motion (msq.tasks.inpaint; msq.tasks.cli.InpaintConfig).
source: ???         # .npz or .bvh motion; resampled to the tokenizer's fps
mode: prefix        # prefix | suffix | inbetween (temporal) | upper | lower (body region to redo)
text: null          # optional description
keep: null          # temporal modes: fraction of frames kept (null = 0.3)
fps: null           # the source's frame rate when its file stores none
fit_iters: 100      # steps fitting the generated tokens so the decoded kept part is the source's (msq.tasks.token_fit; 0.77 s median for 196 frames on 2 idle threads); 0 = the tokens as sampled
fit_reg: 0.1        # weight holding the generated part near what was sampled during that fit
fit_feet: false     # that fit also keeps planted feet still and the lowest foot on its ground (msq.tasks.foot_fit's skate and ground terms)
steps: 5
cfg: 4.0
checkpoint: checkpoints/msq-t2m   # generator bundle (msq.transformer_io.save_generator)
text_model: null    # text-encoder folder; null = the bundle's (MiniLM by default)
out: ???            # output Motion NPZ
video: null         # optional MP4 of the result (msq.skeleton_video)
temperature: 1.0
top_k: null         # sample among the k most likely codes; null = all
seed: 0
precision: fp32     # fp32 | bf16 (bfloat16 autocast: faster on CPUs with bf16 units, ids not bit-exact)
cleanup: false      # foot contact cleanup on the output (msq.foot_cleanup; configs/cleanup/feet.yaml)
