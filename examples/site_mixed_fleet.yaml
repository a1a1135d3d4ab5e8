# The dispatch benchmark site: a mixed fleet where the choice of excavator matters. Two Cat 365C L
# (4 m3 buckets) and two XCMG XE490DK (1.9 m3) load two truck types, eight rigid 30 t and six
# 55 t trucks, for an 8 h shift (schedule fidelity, distribution travel). Two dumps: a near
# crusher pad (two trucks at a time, 70 s) about 0.8 km west and a far spoil dump (two at a
# time) about 2.3 km west. The short ramp to the near dump (H-N) is barred to the 55 t trucks,
# which reach it the long way, past A. A 55 t truck under a small bucket takes 22 passes
# (about 5.5 min) against 11 under a big one. Coordinates in metres, x east, y north; the truck
# figures are estimates in the range of the Cat 770/772 and 740 handbooks, not a model's specs.
name: mixed-fleet site
origin: {latitude_deg: 47.3769, longitude_deg: 8.5417, altitude_m: 410.0}
seed: 21
shift_h: 8.0

soil: {bank_density_t_m3: 1.8, swell: 0.25}

excavators:
  - id: big1
    machine: cat-365cl
    pose: {xy_m: [209.0, 120.0], heading_deg: 90.0}
    tree: ../trees/library/truck_loading.xml
    loading:
      stand: {node: L1}
      staging: {node: S1, edge: Q1-S1}
      pass_cycle: {distribution: lognormal, mean_s: 17.0, std_s: 2.5, min_s: 11.0}
      bucket_fill: {distribution: normal, mean: 0.9, std: 0.05, min: 0.7, max: 1.05}
  - id: big2
    machine: cat-365cl
    pose: {xy_m: [409.0, -120.0], heading_deg: -90.0}
    tree: ../trees/library/truck_loading.xml
    loading:
      stand: {node: L4}
      staging: {node: S4, edge: Q2-S4}
      pass_cycle: {distribution: lognormal, mean_s: 17.0, std_s: 2.5, min_s: 11.0}
      bucket_fill: {distribution: normal, mean: 0.9, std: 0.05, min: 0.7, max: 1.05}
  - id: small1
    machine: xcmg-xe490dk
    pose: {xy_m: [207.5, -120.0], heading_deg: -90.0}
    tree: ../trees/library/truck_loading.xml
    loading:
      stand: {node: L2}
      staging: {node: S2, edge: Q1-S2}
      pass_cycle: {distribution: normal, mean_s: 14.0, std_s: 1.8, min_s: 9.0}
      bucket_fill: {distribution: normal, mean: 0.9, std: 0.05, min: 0.7, max: 1.05}
  - id: small2
    machine: xcmg-xe490dk
    pose: {xy_m: [407.5, 120.0], heading_deg: 90.0}
    tree: ../trees/library/truck_loading.xml
    loading:
      stand: {node: L3}
      staging: {node: S3, edge: Q2-S3}
      pass_cycle: {distribution: normal, mean_s: 14.0, std_s: 1.8, min_s: 9.0}
      bucket_fill: {distribution: normal, mean: 0.9, std: 0.05, min: 0.7, max: 1.05}

dumps:
  - {id: near, node: DN, capacity: 2,
     duration_s: {distribution: normal, mean_s: 70.0, std_s: 8.0, min_s: 50.0}}
  - {id: far, node: DF, capacity: 2,
     duration_s: {distribution: normal, mean_s: 60.0, std_s: 8.0, min_s: 40.0}}

roads:
  speed_limit_m_s: 11.1
  nodes:
    - {id: P, xy_m: [0.0, -80.0]}
    - {id: H, xy_m: [0.0, 0.0]}
    - {id: Q1, xy_m: [200.0, 0.0]}
    - {id: Q2, xy_m: [400.0, 0.0]}
    - {id: S1, xy_m: [200.0, 60.0]}
    - {id: L1, xy_m: [200.0, 120.0]}
    - {id: S2, xy_m: [200.0, -60.0]}
    - {id: L2, xy_m: [200.0, -120.0]}
    - {id: S3, xy_m: [400.0, 60.0]}
    - {id: L3, xy_m: [400.0, 120.0]}
    - {id: S4, xy_m: [400.0, -60.0]}
    - {id: L4, xy_m: [400.0, -120.0]}
    - {id: N, xy_m: [-400.0, 150.0]}
    - {id: J, xy_m: [-650.0, 180.0]}
    - {id: DN, xy_m: [-720.0, 120.0]}
    - {id: A, xy_m: [-800.0, 300.0]}
    - {id: DF, xy_m: [-2200.0, 500.0]}
  edges:
    - {from: P, to: H, speed_limit_m_s: 8.0}
    - {from: H, to: Q1, speed_limit_m_s: 8.0}
    - {from: Q1, to: Q2, speed_limit_m_s: 8.0}
    - {from: Q1, to: S1, speed_limit_m_s: 6.0}
    - {from: S1, to: L1, speed_limit_m_s: 4.0}
    - {from: Q1, to: S2, speed_limit_m_s: 6.0}
    - {from: S2, to: L2, speed_limit_m_s: 4.0}
    - {from: Q2, to: S3, speed_limit_m_s: 6.0}
    - {from: S3, to: L3, speed_limit_m_s: 4.0}
    - {from: Q2, to: S4, speed_limit_m_s: 6.0}
    - {from: S4, to: L4, speed_limit_m_s: 4.0}
    - {from: H, to: N, speed_limit_m_s: 7.0, barred_types: [rigid-55t]}  # steep, narrow ramp
    - {from: N, to: J, speed_limit_m_s: 8.0}
    - {from: H, to: A}
    - {from: A, to: J, speed_limit_m_s: 8.0}
    - {from: J, to: DN, speed_limit_m_s: 5.0}
    - {from: A, to: DF}

truck_types:
  - name: rigid-30t
    rated_payload_t: 30.0
    max_payload_t: 33.0
    bed: {length_m: 5.5, width_m: 3.2, depth_m: 1.2, floor_height_m: 2.0}
    empty_speed_m_s: 11.0
    loaded_speed_m_s: 7.5
    length_m: 9.0
    width_m: 3.6
    accel_m_s2: 0.6
    decel_m_s2: 2.5
  - name: rigid-55t
    rated_payload_t: 55.0
    max_payload_t: 60.0
    bed: {length_m: 6.5, width_m: 3.6, depth_m: 1.6, floor_height_m: 2.3}
    empty_speed_m_s: 10.0
    loaded_speed_m_s: 6.5
    length_m: 10.5
    width_m: 4.2
    accel_m_s2: 0.5
    decel_m_s2: 2.2

fleet:
  - {type: rigid-30t, count: 8, prefix: t}
  - {type: rigid-55t, count: 6, prefix: b}

park: {node: P, depart_interval_s: 20}

dispatch: {policy: lookahead, payload_band: [0.95, 1.05]}

haul_travel:
  model: distribution
  factor: {distribution: lognormal, mean: 1.05, std: 0.08, min: 0.9}
