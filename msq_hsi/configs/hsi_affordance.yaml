# hsi affordance: stage 1's map of a scene for a sentence (hsi.affordance_cmd; typed by
# hsi.affordance_cmd.AffordanceCommandConfig). Example:
#   hsi affordance scene=demo:bedroom text="lie down on the bed" out=map.npz render=map.png
scene: demo:living_room   # a scene any scene_loader reads
text: sit on the sofa     # the instruction
loader: auto              # scene_loader plugin
target: null              # instance id instead of the one the sentence names
start: null               # [x, y] start of the planned path the crop is centred on
checkpoint: checkpoints/affordance   # the stage-1 model
out: outputs/affordance/map.npz      # the map (points, map, crop transform)
render: null              # a .png picture of the map (top-down and three-quarter, per channel)
seed: 0                   # seed of the start spot and the crop's points
crop_size: 4.0            # m
crop_points: 8192         # points in the crop the model reads
planner: astar            # planner plugin (the path the crop is centred on)
planner_options: {}       # options of the planner, e.g. {speed: 1.3}
