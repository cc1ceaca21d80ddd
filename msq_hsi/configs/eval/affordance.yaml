# @package _global_
# python -m affordance.evaluate (typed by affordance.evaluate.EvalConfig): stage-1 figures on
# held-out crops (map error vs the mean map and a text-blind model; target hit per action).
checkpoint: checkpoints/affordance   # the model (AffordancePredictor folder)
data: outputs/affordance/crops/test  # held-out crops (centred), python -m affordance.train build
blind: null                          # a text-blind model folder (text_drop=1.0); null = the model with its text withheld
out: outputs/affordance/eval         # writes OUT.md and OUT.json
limit: null                          # first N crops
batch_size: 8
threads: 0
