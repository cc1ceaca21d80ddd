# msq convert: any motion file -> the project's Motion NPZ, or a Motion NPZ -> BVH.
input: ???          # .bvh, .amc (with asf=), or .npz
output: ???         # .npz or .bvh
asf: null           # skeleton file for .amc input
rig: null           # BVH naming table (msq/io/rigs/*.yaml name or a path); null = auto-detect
fps: null           # override the input's frame rate
resample: null      # resample to this frame rate before writing
text: null          # description to store with the motion
