# Pretrained vs from scratch: can an agent pretrained on a pool of diverse amputees cut the
# ~4000 strides (~70 min) the paper needed (harmonic-rl, Section IV-C)?
#
# An agent trains on a pool of 12 subjects (1000 strides each, round-robin by batch); each of
# 12 other subjects then trains for 1000 strides once from the pretrained weights and once
# from scratch, on the same gait noise. The convergence stride is the first from which the
# 50-stride rolling RMSE stays within 5% of its final plateau (censored at the budget).
study:
  name: pretrained-vs-scratch
  seed: 20261214
  description: pool of 12 x 1000 strides; 12 test subjects x 1000 strides, both inits
cohort:
  spec: default
learning:
  representation: fourier
  batch_size: 100
  target_samples: 8000
outcome:
  window_strides: 50
  target: normative
protocol:
  kind: pretrained_vs_scratch
  test_subjects: 12
  budget_strides: 1000
  pretrain:
    pool_size: 12
    strides_per_subject: 1000
  convergence:
    metric: knee_rmse_deg
    window: 50
    tolerance: 0.05
