# Procedural furnished rooms (scenes.procedural, typed by SceneConfig / RoomConfig).
# `source` may also be a demo room ("demo:living_room", "demo:bedroom", "demo:office"), a layout
# .json or a .scene.npz. Lengths in metres; [low, high] ranges are drawn uniformly per room.
source: procedural
seed: 0
generator:
  room_type: null            # null: drawn from room_types
  room_types: [living_room, bedroom, office, dining]
  width: [3.5, 7.0]          # interior, x
  depth: [3.5, 7.0]          # interior, y
  height: [2.5, 3.0]
  wall_thickness: 0.1
  door_probability: 0.9
  door_width: 0.9
  door_keepout: 0.9          # free depth kept in front of the door
  wall_gap: 0.02             # between a wall-standing piece and its wall
  clearance: 0.15            # between unrelated footprints
  group_gap: 0.03            # within a group (a table and its chairs, a bed and nightstands)
  body_radius: 0.22          # walking body disc of the reachability grid
  reach: 0.15                # an object counts as reached within body_radius + reach
  grid_resolution: 0.05
  real_models: 0.0           # probability a sofa/table/stool/bookshelf/cabinet is a Poly Haven model
  counts: {}                 # e.g. {living_room.armchair: [0, 2], dining.chair: [4, 6]}
  max_attempts: 40           # placement tries per piece
  room_attempts: 20          # whole-room retries when a required piece does not fit
