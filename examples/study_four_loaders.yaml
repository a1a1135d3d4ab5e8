# A 1,000-run study of the four-loader site (8 h each): five fleet sizes x four dispatch
# policies x 50 seeds, faults as in the site file. `digsite fleet study
# examples/study_four_loaders.yaml` runs it on a local Dask cluster of 2 workers (--workers N,
# --scheduler ADDRESS) and writes its rows to study_four_loaders.parquet beside this file;
# run it again to resume, or add levels to extend it.
name: four-loader fleet study
site: site_four_loaders.yaml
hours: 8
design: grid
factors:
  trucks: [8, 12, 16, 20, 24]
  policy: [least_truck_wait, sptf, lp_queue, lookahead]
  pass_cycle_scale: [1.0]
  speed_scale: [1.0]
  faults: [true]
  seed: {from: 0, count: 50}
out: ../out/study_four_loaders.parquet
