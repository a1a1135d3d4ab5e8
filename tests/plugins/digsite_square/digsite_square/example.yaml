# A square pile (the digsite-square plugin's task kind): centre, side and the material's top.
kind: square_pile
name: square pile 6 m
machine: square-320
centre_m: [0.0, 0.0]
heading_deg: 0.0
side_m: 6.0
material_top_m: 0.3
dump:
  mode: fixed
  point_base_m: [0.0, -5.5, 1.0]
