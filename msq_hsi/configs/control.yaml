# msq control: pelvis trajectory -> motion (msq.tasks.control; msq.tasks.cli.ControlConfig).
trajectory: ???     # .npy (T, 3) pelvis positions, metres, z-up, at the tokenizer's fps (20)
text: null          # optional description
length: null        # frames >= T (the rest is free); null = T
heading: travel     # travel: the root faces where the pelvis goes | none: root rotation 0
root: trajectory    # trajectory: the asked root replaces the decoded one (exact path) | tokens: the root the pelvis tokens decode to | generated: the root all scales decode to
pelvis_tokens: fit  # fit: pelvis-scale tokens fitted to the path through the decoder (msq.tasks.token_fit) | encode: the encoder's ids of the path
fit_iters: 40       # fitting steps (pelvis_tokens=fit; 0.22 s median for 196 frames on 2 threads)
foot_fit_iters: 60  # the foot fit: every generated scale fitted so the decoded root follows the path and planted feet stay still (msq.tasks.foot_fit; 0.56 s median for 160 frames on 2 threads); 0 = as sampled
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
