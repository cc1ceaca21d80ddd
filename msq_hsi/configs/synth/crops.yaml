# @package _global_
# python -m hsi.synth.crops (typed by hsi.synth.crops.CropsConfig): cached stage-1 crops
# from a dataset (train: jittered, val/test: centred); resumable.
dataset: outputs/synth300     # an `hsi synth` folder, afford-motion's HUMANISE or the HUMANISE release
format: auto                  # auto | synth | afford_motion | humanise
scannet: null                 # the ScanNet scans (the real sets' scenes)
smplx: null                   # SMPL-X model folder (the HUMANISE release)
allow_pickle: false           # the HUMANISE release stores pickles: read them only if you trust them
out: outputs/affordance/crops
train_crops: 2                # jittered crops per training sample
workers: 2
limit: null                   # first N samples of each split (tests)
progress: true
