# `hsi synth` (hsi.synth.dataset; schema hsi.synth.dataset.SynthConfig): procedural scenes ->
# motions -> HUMANISE alignment -> sentences -> a HUMANISE-layout dataset. Example:
#   hsi synth n_scenes=500 per_scene=20 out=outputs/synth workers=2
#   hsi synth preset=small out=outputs/synth_small     (configs/synth/small.yaml)
n_scenes: 20                 # rooms; scene i is generated from (seed, i) alone
per_scene: 20                # samples wanted per room (fewer when its targets run out)
out: outputs/synth           # dataset folder; a rerun resumes it (manifest.json)
actions: [walk, sit, stand_up, lie]  # actions sampled: walk, sit, stand_up, lie
weights: null                # one per action (null: equal); actions with no target are skipped
seed: 0                      # dataset seed (scene i depends on (seed, i) alone)
workers: 2                   # processes; the output bytes do not depend on this
split: [0.8, 0.1, 0.1]       # train / val / test share of scenes (tenths, per block of ten)
attempts: 4                  # budget: a scene stops after per_scene x attempts tries
drop_after: 3                # a target is given up after this many tries if its success rate ...
min_success: 0.2             # ... is below this (a chair pushed under its table never works)
walk_length: [1.0, 3.5]      # m; walk-to paths: a straight part, then an optional turn ...
walk_turn_deg: 90.0          # ... of up to this many degrees either way
turn_in_probability: 0.5     # sit: share of clips that come in facing the seat, turn and sit
quality_check: true          # reject motions failing hsi.synth.quality.check_motion
compress: false              # deflate the motion NPZs (smaller; bytes then depend on zlib)
write_scenes: true           # ScanNet files under scenes/<scene_id>/
progress: true               # tqdm bar
overwrite: false             # replace a folder made with other settings (else an error)
stop_after: null             # stop after this many scenes (tests: a simulated crash)
generator: {}                # scenes.procedural.RoomConfig overrides, e.g. {room_types: [bedroom]}
align:                       # hsi.synth.align.AlignConfig overrides (configs/synth/align.yaml)
  tries: 4                   # placements per attempt; a new motion is often the better retry
