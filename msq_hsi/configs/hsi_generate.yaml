# hsi generate: a scene and a sentence in, motion in that scene out (hsi.pipeline; typed by
# hsi.generate_cmd.GenerateSceneConfig). Example:
#   hsi generate scene=demo:living_room text="sit on the sofa next to the table" out=outputs/sofa
scene: demo:living_room   # a scene any scene_loader reads: demo:<name>, .scene.npz, layout .json, ScanNet folder, mesh file
text: sit on the sofa     # the instruction (walk to / sit on / stand up from / lie on + an object, or free text)
loader: auto              # scene_loader plugin; auto = chosen by the scene's form
target: null              # instance id to act on instead of the one the sentence names
start: null               # [x, y] start on the floor (m, scene frame); null = a seeded free spot 2-3.5 m away
num: 1                    # motions to return (each with its scores)
seed: 0                   # seed of the start spot, the sampler and the scene points
generator: control        # generator plugin: control (planned pelvis path through MSQ trajectory control) | scene (stage 2: text + affordance tokens)
planner: astar            # planner plugin
hooks: []                 # sampler_hook plugins, e.g. [rerank] or [rerank, resample]
affordance: model         # scene condition: model (stage 1's map) | oracle (affordance_motion's) | none
scorer: proxy             # scorer plugin: proxy (contact within 0.05 m) | humanise (contact at 0)
points: 8192              # scene points sampled for scoring (whole scene, seeded)
crop_size: 4.0            # m, side of afford-motion's crop square around the plan
crop_points: 8192         # points in the crop
fps: 30.0                 # output frame rate (HSI data rate)
checkpoint: null          # generator bundle; null = the generator's own (control: checkpoints/msq-t2m, scene: checkpoints/msq-hsi)
follow: none              # scene: none (the tokens choose the path) | plan (the planned pelvis path as fixed scale-1 tokens)
guide: null               # scene: what cfg amplifies: all (null: text + scene against none) | scene (against the text alone) | text (against the scene alone)
steps: 5                  # K sampling iterations
cfg: 4.0                  # classifier-free guidance scale (1 = none)
temperature: 1.0          # sampling temperature (>= 0; 0 = greedy)
top_k: null               # sample among the k most likely codes; null = all
precision: fp32           # fp32 | bf16
root: trajectory          # control: trajectory (ground path and heading written back) | tokens (the root the pelvis tokens decode to) | generated
pelvis_tokens: fit        # control: fit (pelvis-scale tokens fitted to the plan, msq.tasks.token_fit) | encode
foot_fit_iters: 60        # control, and scene with follow=plan: the generated tokens fitted so planted feet stay still and the root follows the plan (msq.tasks.foot_fit); 0 = as sampled
planner_options: {}       # e.g. {speed: 1.3, hold_s: 0.5} (hsi.planners.AstarConfig)
hook_options: {}          # e.g. {rerank: {n: 8}, resample: {max_inside: 10}}
scene_options: {}         # keyword options for the scene loader
out: outputs/generate     # output folder
render: false             # also write motion.mp4 and motion_sheet.png of the first motion
exporters: [npz, bvh, glb]   # exporter plugins, one file each per motion
