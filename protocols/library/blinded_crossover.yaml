# Blinded crossover at clinical scale: daily comparisons with and without the algorithm,
# blind to the arm (harmonic-rl, Section IV-C).
#
# Twelve subjects, ten daily sessions of 500 strides (about 9 minutes of walking each), five
# per arm in a randomised balanced order. The agent carries over from one of its days to the
# next. Arms are stored as codes A/B; the key is sealed in sealed/allocation_key.json.
study:
  name: blinded-crossover
  seed: 20261213
  description: 12 subjects x 10 days x 500 strides, arms blinded as A/B
cohort:
  n: 12
  spec: default
learning:
  representation: fourier
  n_harmonics: 6
  gamma: 0.7
  learning_rate: 0.7
  momentum: 0.9
  batch_size: 100
  target_samples: 8000
outcome:
  primary: knee_rmse_deg
  window_strides: 50
  target: normative
safety:
  max_consecutive_falls: 10
  max_divergences: 1
protocol:
  kind: blinded_crossover
  days: 10
  strides_per_day: 500
  design: random_balanced
