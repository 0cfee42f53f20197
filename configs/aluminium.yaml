# Sample bare aluminium (data/aluminium; truth in data/README.md): a GGX/Smith metal facet term with
# literature-wide per-wavelength n, k priors. The facet term alone conserves energy, so the DHR ≤ 1
# and DoLP ≤ 1 constraints hold by construction here; the check is that the fit finds Rakic's n, k.
name: aluminium
output: ../reports/runs/aluminium
seed: 0
data:
  goniometer: [../data/aluminium/goniometer_mueller.csv]
  wavelengths: [0.325, 0.6328, 1.06]
  dhr: {path: ../data/aluminium/dhr.txt, format: two-column, theta_i_deg: 8, specular_included: true}
model:
  preset: ggx_smith
  options: {}
parameters:
  n: {prior: uniform, lower: 0.05, upper: 5.0}
  k: {prior: uniform, lower: 1.0, upper: 20.0}
  alpha: {prior: log_uniform, lower: 0.005, upper: 1.0, shared: true}
fit:
  likelihood: {dhr: data}
  optimizer: {n_starts: 3, n_screen: 32}
  sampler: {max_steps: 600, check_every: 100}
  n_check_draws: 3
spectral: {approach: recommend}
export: {enabled: true}
scenes: []
