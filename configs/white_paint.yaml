# The main job on the embedded sample data: the glossy white paint (data/README.md gives the truth).
# Default profile: MAP, then a posterior sampled until it meets the convergence rule (R-hat < 1.01
# and bulk ESS >= 400 on the draws the verdict judges; independence_t after a 200-step pilot),
# then a few posterior-draw checks. max_seconds bounds the sampler's wall time: a run it stops
# reports "posterior not converged". 16 walkers, not 32: R-hat < 1.01 needs about the same chain
# length per walker either way (measured: 800 steps × 16 walkers, R-hat 1.0096, ESS 1,191, against
# 1,075 × 32, R-hat 1.0092, ESS 3,337), so half the walkers cost 0.37× the density evaluations.
name: white_paint
output: ../reports/runs/white_paint
seed: 0
data:
  goniometer: [../data/white_paint/goniometer_mueller.csv, ../data/white_paint/goniometer_scalar.csv]
  wavelengths: [0.6328, 1.06]
  dhr: {path: ../data/white_paint/dhr.txt, format: two-column, theta_i_deg: 8, specular_included: true}
model:
  preset: priest_germer_shadowed
  options: {bulk: [polarized_bulk]}
parameters:
  n: {prior: uniform, lower: 1.2, upper: 2.5}
  k: {prior: uniform, lower: 0.0, upper: 0.5}
  sigma: {prior: log_uniform, lower: 0.01, upper: 1.0, shared: true}
  rho_B: {prior: uniform, lower: 0.0, upper: 0.99}
fit:
  likelihood: {dhr: data}
  optimizer: {n_starts: 3, n_screen: 32}
  sampler: {moves: independence_t, adapt_steps: 200, max_steps: 4000, check_every: 25,
            nwalkers: 16, r_hat_below: 1.01, ess_above: 400, max_seconds: 900}
  n_check_draws: 3
spectral: {approach: recommend}
export: {enabled: true}
scenes:
  # the paper's virtual DHR (Figs. 5-6): a sphere on a perfect mirror under a uniform sky
  - {name: virtual_dhr, kind: mirror_sphere, effects: [sky], polarization: stokes, wavelengths_um: [0.6328, 0.8, 1.06], size: 128}
  # thermal emission (Fig. 7): the DoLP image marks any region with DoLP > 1
  - {name: emission, kind: sphere, effects: [emission], temperature_k: 300, polarization: stokes, wavelengths_um: [1.06], size: 128}
