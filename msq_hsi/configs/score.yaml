# hsi score: HUMANISE / afford-motion figures of a motion in a scene, on the capsule body proxy
# (hsi/scoring/scorer.py; schema hsi.scoring.scorer.ScoreCommandConfig). Example:
#   hsi score motion=outputs/sit.npz scene=demo:living_room target=sofa action="sit on the sofa"
# motion, scene, target, action and json are read as plain strings (not hydra values)
motion: null              # required: a Motion NPZ (joints (T, 22, 3), z-up metres, scene frame)
scene: null               # required: demo:living_room, a .scene.npz, a mesh file, a ScanNet folder
target: null              # instance id or label of the target object; null: no goal distance
action: null              # "stand up" anchors the goal at the first frame; null: the motion's text
scorer: proxy             # a `scorer` plugin: proxy (contact within 0.05 m) or humanise (0 m)
num_points: 8192          # scene points sampled over the scene surface
seed: 0                   # seed of the scene point sample
json: null                # also write the figures to this JSON file
contact_threshold: null   # m; a scene point this close to the skin is a contact; null: the
                          # scorer's default (proxy 0.05, humanise 0)
foot_contact_height: 0.05 # m; a foot joint this close to its support counts as planted
support_search: 0.05      # m; surfaces higher than this above a foot do not support it
sole_offset: 0.0          # m; how far the sole lies below the foot joints
fps: 30.0                 # only for bare joint arrays; a Motion file has its own
