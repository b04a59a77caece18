# Step budget: how good is the knee after a clinically realistic number of training strides?
#
# Each of 12 subjects trains from scratch for 250, 500, 1000, 2000 and 4000 strides (the
# paper's convergence took about 4000), then walks 100 strides greedily without exploration;
# the same evaluation walk with the body-mass-normalised knee gives the reference.
study:
  name: step-budget
  seed: 20261215
  description: 12 subjects x budgets 250-4000 strides, 100 evaluation strides
cohort:
  n: 12
  spec: default
learning:
  batch_size: 50
  target_samples: 8000
outcome:
  window_strides: 50
  target: normative
protocol:
  kind: step_budget
  budgets: [250, 500, 1000, 2000, 4000]
  eval_strides: 100
