# The paper's Table II and Fig. 4 on a cohort, with all four knee phases tuned (on this walker
# the room is in stance: benchmarks/ceiling_table.py). Four subjects (the first four of
# reproduce_table2_swe.yaml: same seed, same draws) each train with the Fourier state and with
# the time-domain extrema state, on the same gait noise, with Table I's hyper-parameters but two:
# 1000 strides (10 iterations of 100, not 40) and 1000 target samples (not 8000), as the other
# four-phase protocols (quickstart, tuner_comparison_small) keep. The reason is the cost of a
# fit: with a 12-dimensional action each of its 50 gradient steps minimises the Q-function over
# the box once per stored transition; at 8000 transitions one 4000-stride run had taken 13
# CPU-minutes without finishing, at 1000 one had taken 4.5 (a whole swing-extension run: 1.5-3).
# Part of the set that `kneestudy reproduce` runs for docs/reproduction.md, beside
# reproduce_table2_swe.yaml and tuner_comparison_small.yaml.
study:
  name: reproduce-table2-four-phases
  seed: 20261216
  description: 4 subjects x {fourier, time} x 1000 strides, all four phases, 1000 target samples (paper Table II)
cohort:
  n: 4
  spec: default
learning:
  phases: [stf, ste, swf, swe]
  n_harmonics: 6
  gamma: 0.7
  learning_rate: 0.7
  momentum: 0.9
  batch_size: 100
  target_samples: 1000
outcome:
  window_strides: 50
  target: normative
protocol:
  kind: representation_comparison
  representations: [fourier, time]
  strides: 1000
