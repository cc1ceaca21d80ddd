# Procedural bedrooms: the procedural defaults with the room type fixed.
defaults:
  - procedural
  - _self_

generator:
  room_type: bedroom
