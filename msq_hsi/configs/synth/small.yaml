# The ready small dataset for tests and the demo: 200 samples, about 25 CPU-seconds (some 15 s
# on two free cores): `hsi synth preset=small out=...` or `hsi.synth.dataset.small_dataset(out)`.
defaults:
  - default
  - _self_
n_scenes: 8
per_scene: 25
out: outputs/synth_small
workers: 2
