# The main job on the embedded sample data: the glossy white paint (data/README.md gives the truth).
# Fast profile: MAP, a short posterior and a few posterior-draw checks; raise fit.sampler.max_steps
# (e.g. 3000) for converged intervals.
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
  sampler: {max_steps: 300, check_every: 100}
  n_check_draws: 3
spectral: {approach: recommend}
export: {enabled: true}
