# Backfill: the trench of a trench task, 4.0 m long, 1.2 m wide, 0.8 m deep, with its spoil
# heaped beside it (0.7 m high, 0.4 m from its edge), returned into it in lifts of 0.4 m by a
# Cat 320 working from the trench's other side.
kind: backfill
name: backfill 4 x 1.2 x 0.8 m
machine: cat-320
start_m: [0.0, 0.0]          # middle of the trench's beginning edge, map frame
heading_deg: 0.0
length_m: 4.0
width_m: 1.2
depth_m: 0.8
ground_height_m: 0.0
spoil_side: left             # the heap, looking along the heading
spoil_gap_m: 0.4
spoil_height_m: 0.7
lift_thickness_m: 0.4
tolerance_m: 0.05
dump:
  mode: floating             # where overfill goes: beside the trench, away from the heap
  points_map_m: [[5.0, -4.5, 1.2]]
end_condition:
  mode: regular
  margin_m: 0.05
