# @package _global_
# msq evaluate-prompts (typed by msq.eval.prompts.PromptsEvalConfig): the everyday prompt suite.
#   msq evaluate-prompts checkpoint=checkpoints/msq-t2m out=outputs/eval/prompts
checkpoint: checkpoints/msq-t2m        # t2m generator bundle
suite: everyday     # a YAML file of categories, or a name under configs/prompts/
samples: 3          # generations per prompt (seeds seed, seed + 1, ...)
seed: 0             # first seed of the samples
steps: 5            # K sampling iterations
cfg: 4.0            # classifier-free guidance scale
temperature: 1.0    # sampling temperature (0 = greedy)
precision: fp32     # fp32 | bf16
length: null        # frames at 20 fps; null = the bundle's length estimator (as a user gets it)
out: outputs/eval/prompts   # writes OUT.md and OUT.json
threads: 1          # torch threads; 0 = torch's default
