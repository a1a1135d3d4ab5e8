# Cat 320 (reach boom, R2.9 stick, HD 1.19 m3 bucket): the ~20 t class machine of the catalogue.
# Figures from Caterpillar's 320 Hydraulic Excavator technical specifications (AEXQ/"320 Tier 4
# Final" sheet, as republished e.g. at stowerscat.com and codeready.org); estimates say why.
name: square-320
display_name: Cat 320 as shipped by the digsite-square example plugin
mass_t: {value: 22.5, source: "Cat 320 technical specifications: operating weight 22 500 kg (reach boom, R2.9 stick, HD 1.19 m3 bucket, 790 mm shoes)"}
arm:
  boom_m: {value: 5.7, source: "Cat 320 spec: reach boom 5.7 m (18'8\")"}
  stick_m: {value: 2.9, source: "Cat 320 spec: reach stick R2.9 (9'6\")"}
  bucket_m: {value: 1.47, source: "Cat 320 spec: bucket tip radius 1470 mm (HD bucket)"}
  boom_foot_x_m: {value: 0.15, estimate: "boom foot pin position not published; read off the general dimensions drawing"}
  boom_foot_z_m: {value: 2.0, estimate: "boom foot pin height not published; read off the general dimensions drawing"}
joints:
  swing: {range_deg: [-180, 180], rate_deg_s: {value: 67.8, source: "Cat 320 spec: swing speed 11.3 rpm = 67.8 deg/s"}, accel_deg_s2: {value: 45, estimate: "a 90 deg swing in about 2.5 s, typical for a 20 t machine"}}
  boom: {range_deg: {value: [-50, 62], estimate: "chosen so the kinematics give the published 9.85 m ground reach and 6.7 m dig depth"}, rate_deg_s: {value: 30, estimate: "full boom stroke in about 3.7 s"}, accel_deg_s2: {value: 70, estimate: "hydraulic ramp of about 0.4 s"}}
  stick: {range_deg: {value: [-160, -35], estimate: "typical stick cylinder travel of 125 deg"}, rate_deg_s: {value: 40, estimate: "full stick stroke in about 3 s"}, accel_deg_s2: {value: 90, estimate: "hydraulic ramp of about 0.45 s"}}
  bucket: {range_deg: {value: [-175, 45], estimate: "typical bucket linkage travel of 220 deg"}, rate_deg_s: {value: 70, estimate: "full curl in about 3 s"}, accel_deg_s2: {value: 180, estimate: "hydraulic ramp of about 0.4 s"}}
bucket:
  heaped_m3: {value: 1.19, source: "Cat 320 spec: HD bucket 1.19 m3 (1.56 yd3)"}
  width_m: {value: 1.3, estimate: "width of a 1.19 m3 HD bucket (Cat bucket tables list 1.2 to 1.4 m)"}
band:
  r_min_m: {value: 4.5, estimate: "safe band 5.0-7.0 m of ETH's 12 t M545, scaled by reach (9.85 m vs about 8 m)"}
  r_max_m: {value: 7.0, estimate: "safe band 5.0-7.0 m of ETH's 12 t M545, scaled by reach"}
  r_o_m: {value: 0.5, estimate: "overlap of about half a bucket width"}
  typical_dig_depth_m: {value: 2.0, estimate: "depth used to check the band is reachable while digging"}
  max_dig_depth_m: {value: 6.7, source: "Cat 320 spec: maximum digging depth 22 ft (6.7 m)"}
undercarriage:
  track_length_m: {value: 4.45, source: "Cat 320 spec: track length 4450 mm"}
  track_gauge_m: {value: 2.38, source: "Cat 320 spec: track gauge 2380 mm"}
  shoe_width_m: {value: 0.79, source: "Cat 320 spec: 790 mm triple grouser shoes"}
  tail_swing_radius_m: {value: 2.83, source: "Cat 320 spec: tail swing radius 2830 mm"}
  min_turning_radius_soft_m: {value: 4.0, estimate: "about one track length, so the tracks do not bulldoze soft ground when turning"}
performance:
  travel_speed_m_s: {value: 1.58, source: "Cat 320 spec: maximum travel speed 5.7 km/h"}
  turn_rate_deg_s: {value: 25, estimate: "counter-rotation on firm ground of about 14 s per turn"}
lidar_mount_m: {value: [0.8, 1.0, 3.0], estimate: "cab roof, left front corner; Cat 320 cab height 2.96 m"}
