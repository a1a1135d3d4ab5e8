# A small pad graded to a plane: 6 x 4 m, 2 % along and -2 % across, over an uneven existing
# ground (a seeded relief of up to +-0.3 m, 10 cm high on average); the excess goes to the spoil point.
kind: grade
name: pad 6 x 4 m at 2 %
machine: cat-320
centre_m: [0.0, 0.0]
heading_deg: 0.0
length_m: 6.0
width_m: 4.0
design_height_m: 0.0          # at the pad's centre
long_slope_percent: 2.0       # rise along the heading
cross_slope_percent: -2.0     # rise to the left of it
existing:
  relief_m: 0.3
  bias_m: 0.1
  wavelength_m: 4.0
  seed: 7
tolerance_m: 0.05
dump:
  mode: floating              # the spoil point, beside the pad
  points_map_m: [[3.0, -6.0, 1.2]]
end_condition:
  mode: regular
  margin_m: 0.05
