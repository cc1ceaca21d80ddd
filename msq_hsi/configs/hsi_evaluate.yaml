# hsi evaluate: a generator over a benchmark's cases (hsi.evaluate; typed by
# hsi.evaluate.run.EvaluateConfig). Examples:
#   hsi evaluate data=outputs/synth200 generator=control out=outputs/eval/control
#   hsi evaluate ... shard=0/4 out=outputs/eval/s0     (then: hsi evaluate merge inputs=[...] out=...)
#   hsi evaluate ... executor=ray ray_address=auto
data: outputs/synth200    # dataset folder: hsi synth's, afford-motion's or the HUMANISE release
format: auto              # auto | synth | afford_motion | humanise
scannet: null             # ScanNet scans (the real datasets' scenes)
smplx: null               # SMPL-X model folder (the HUMANISE release)
allow_pickle: false       # the HUMANISE release stores pickles: read them only if you trust them
split: test               # synth: train | val | test (held-out scenes) | all; real: train | test | all
generator: control        # generator plugin
hooks: []                 # sampler_hook plugins, e.g. [rerank]
hook_options: {}          # options per hook, e.g. {rerank: {n: 8}}
pipeline: {}              # more hsi.pipeline.PipelineConfig settings, e.g. {cfg: 4.0, steps: 5}
cases: 1024               # cases, a seeded selection (fewer when the split has fewer)
samples: null             # motions per case; null = the protocol's (afford_motion 1, humanise 10)
runs: 1                   # repeated with other seeds: mean and 95 % interval over runs
protocol: afford_motion   # afford_motion (8192-point crop, contact 0.05 m) | humanise (32,768 scene points, contact 0)
actions: [walk, sit, stand up, lie]   # the actions whose cases are selected
seed: 2023                # afford-motion's
apd_samples: 20           # APD: samples of one case (afford-motion's k)
apd_cases: 32             # the first N cases draw apd_samples samples for APD (0 = no APD)
real: true                # the "Real" row: the dataset's motions scored the same way
evaluator: checkpoints/msq-eval   # text-motion retrieval of the generated motions
retrieval: true           # R@1 / R@3 of the motions by their instructions (needs 32+ motions per row)
out: outputs/evaluate     # cases.jsonl, table.md / .json, plots/, worst.png, motions/
shard: 0/1                # i/n: this run's disjoint slice of the cases
workers: 1                # local processes (executor=local) or Ray CPUs (a local Ray)
executor: local           # local | ray
ray_address: null         # a running Ray cluster ("auto", "host:port"); null = start a local one
worst: 8                  # cases in worst.png
progress: true            # print the cases done and the rate
