# hsi demo: the most complete pipeline the project has (it grows with the project).
# 1. scene: `hsi generate` on the room and the instruction below (grounding, A* plan, the
#    "control" generator, scores in the room, MP4 + contact sheet, NPZ / BVH / GLB / scores);
# 2. data engine: the same request synthesised on the synthetic body (walk to the grounded seat
#    and sit down), quality-checked and scored the same way: the reference;
# 3. mocap: import a real CMU take, convert it to both representations and back, export BVH
#    and re-import it (skipped with a note when ../shared/data is absent);
# 4. motion tasks with the shipped generator bundle (see tasks_checkpoint below).
room: demo:living_room   # any scene a scene_loader reads, or demo:<name>
instruction: sit on the sofa   # what the person should do (hsi generate's text=)
loader: auto             # scene_loader plugin
start: [2.2, -1.4]       # start position (m) on the floor
seed: 0                  # seed of every stage
generator: control       # generator plugin of the scene stage: control | scene (stage 2)
scene_checkpoint: checkpoints/msq-hsi   # generator=scene's bundle
follow: none             # generator=scene: none | plan (the planned pelvis path fixed)
guide: all               # generator=scene: what cfg amplifies: all | scene | text
also: [scene]            # generators run on the same request beside it, scored and exported (scene_motion_<name>.*)
hooks: []                # sampler_hook plugins of the scene stage, e.g. [rerank]
affordance: model        # stage 1's map of the request: model | oracle | none (drawn to affordance.png)
affordance_checkpoint: checkpoints/affordance   # the stage-1 model
width: 640               # render size
height: 480              # render height (px)
camera: threequarter     # threequarter | topdown | follow
take: null               # BVH or AMC file; null = <data_root>/cmu/131_01.bvh
data_root: null          # real-data folder; null = $MSQ_HSI_DATA, else ../shared/data beside the checkout
asf: null                # the ASF skeleton when take is an .amc file
fps: null                # override the take's frame rate (header rates can be wrong)
out: outputs/demo        # output folder (summary.md, videos, exports)
plot_frames: 6           # keyframes in the mocap stage's plot
# the generator bundle of stages 1 and 4 (relative to the repository root); stage 4:
# text-to-motion and inpainting of the data engine's motion, skipped without the bundle
tasks_checkpoint: checkpoints/msq-t2m
tasks:
  text: a person walks forward and sits down on a chair   # text-to-motion sentence
  inpaint_modes: [inbetween, upper]  # inpainting modes run (prefix | suffix | inbetween | upper | lower)
  steps: 5                   # sampling steps of every task
  seed: 0                # seed of the task samples
  video_size: 256            # skeleton videos (px; side-by-side ones are twice as wide)
