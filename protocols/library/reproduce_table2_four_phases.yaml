# The paper's Table II and Fig. 4 on a cohort, with all four knee phases tuned (on this walker
# the room is in stance: benchmarks/ceiling_table.py).
# Six subjects (the first six of representation_comparison.yaml: same seed, same draws) each
# train for 4000 strides (40 iterations of 100, Table I's hyper-parameters) with the Fourier
# state and with the time-domain extrema state, on the same gait noise. Part of the set that
# `kneestudy reproduce` runs for docs/reproduction.md, beside reproduce_table2_swe.yaml
# and tuner_comparison_small.yaml.
study:
  name: reproduce-table2-four-phases
  seed: 20261216
  description: 6 subjects x {fourier, time} x 4000 strides, all four phases (paper Table II)
cohort:
  n: 6
  spec: default
learning:
  phases: [stf, ste, swf, swe]
  n_harmonics: 6
  gamma: 0.7
  learning_rate: 0.7
  momentum: 0.9
  batch_size: 100
  target_samples: 8000
outcome:
  window_strides: 50
  target: normative
protocol:
  kind: representation_comparison
  representations: [fourier, time]
  strides: 4000
