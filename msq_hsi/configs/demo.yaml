# hsi demo: the most complete pipeline the project has (it grows with the project).
# 1. scene: build a room, synthesise "walk to the <target> and sit down" on the synthetic body,
#    write a HUMANISE-style instruction, score the motion in the room, render an MP4 and a
#    contact sheet, export NPZ / BVH / GLB / scores JSON;
# 2. mocap: import a real CMU take, convert it to both representations and back, export BVH
#    and re-import it (skipped with a note when ../shared/data is absent);
# 3. motion tasks with the shipped generator bundle (see tasks_checkpoint below).
room: demo:living_room   # any scene path or demo:<name>
target: sofa             # label of the seat to walk to and sit on
start: [2.2, -1.4]       # start position (m) on the floor
seed: 0
width: 640               # render size
height: 480
camera: threequarter     # threequarter | topdown | follow
take: null               # BVH or AMC file; null = ../shared/data/cmu/131_01.bvh
asf: null                # the ASF skeleton when take is an .amc file
fps: null                # override the take's frame rate (header rates can be wrong)
out: outputs/demo
plot_frames: 6
# 3. motion tasks (hsi/demo/tasks.py) with the generator bundle at tasks_checkpoint: text-to-motion,
#    pelvis trajectory control along the planner's path in the room (scored and rendered there),
#    inpainting of the scene motion; skipped with a note when the bundle is absent.
tasks_checkpoint: checkpoints/msq-t2m   # msq.transformer_io bundle (relative to the repo root)
tasks:
  text: a person walks forward and sits down on a chair   # text-to-motion sentence
  control_text: a person walks   # text condition of trajectory control
  speed: 1.1                 # m/s along the planned path
  pelvis_height: 0.9         # m above the floor
  control_goal: null         # [x, y] end of the path; null = in front of the target seat
  inpaint_modes: [inbetween, upper]
  steps: 5                   # sampling steps of every task
  seed: 0
  video_size: 256            # skeleton videos (px; side-by-side ones are twice as wide)
  points: 8192               # scene points for scoring the control motion
