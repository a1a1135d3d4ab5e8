# A small pit with battered walls: floor 3.0 x 2.0 m, 0.6 m deep, walls 1:2 (V:H), so
# 5.4 x 4.4 m at the ground; dug from its rim by a Cat 320, spoil beside it.
kind: pit
name: pit 3 x 2 x 0.6 m, 1:2 walls
machine: cat-320
centre_m: [0.0, 0.0]
heading_deg: 0.0              # the pit's length runs along this heading
floor_length_m: 3.0
floor_width_m: 2.0
depth_m: 0.6
wall_slope_h_per_v: 2.0       # metres out per metre up (1:2 V:H)
ground_height_m: 0.0
tolerance_m: 0.1              # +-0.1 m of the design surface
dump:
  mode: fixed                 # beside the pit, in the base frame (x forward, y left)
  point_base_m: [3.5, 5.0, 1.2]
end_condition:
  mode: regular
  margin_m: 0.1
