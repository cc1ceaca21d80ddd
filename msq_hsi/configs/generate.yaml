# msq generate: text -> motion (msq.tasks.generate; typed by msq.tasks.cli.GenerateConfig).
text: ???           # the description
length: null        # frames at the tokenizer's fps (20); null = the bundle's length estimator
num: 1              # samples of the text: OUT_0.npz, OUT_1.npz, ...
foot_fit_iters: 0   # the foot fit: the generated tokens fitted so planted feet stay still, the path kept (msq.tasks.foot_fit); 60: skating 0.276 -> 0.107, R@1 0.578 -> 0.552, 0.53 s median a 160-frame sample on 2 threads; 0 = as sampled
steps: 5            # K sampling iterations
cfg: 4.0            # classifier-free guidance scale (1 = none)
checkpoint: checkpoints/msq-t2m   # generator bundle (msq.transformer_io.save_generator)
text_model: null    # text-encoder folder; null = the bundle's (MiniLM by default)
out: ???            # output Motion NPZ
video: null         # optional MP4 of the result (msq.skeleton_video)
temperature: 1.0
top_k: null         # sample among the k most likely codes; null = all
seed: 0
precision: fp32     # fp32 | bf16 (bfloat16 autocast: faster on CPUs with bf16 units, ids not bit-exact)
cleanup: false      # foot contact cleanup on the output (msq.foot_cleanup; configs/cleanup/feet.yaml)
