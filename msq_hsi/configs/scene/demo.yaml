# A built-in demo room: identical on every machine (pure primitives, fixed layout).
# Others: demo:bedroom, demo:office.
defaults:
  - procedural
  - _self_

source: demo:living_room
