# A seconds-long run (closed-form terms only) used by the test suite and for trying the CLI.
# A Lambertian model cannot have the paint's DHR (its T1 against the sphere fails by 19-25 sigma),
# so the sphere here gives the spectral gains and the recommender's check only (t1_reference: false;
# the summary says "T1 not computed"); configs/white_paint.yaml is the paint's physical fit.
name: fast_diffuse
output: ../reports/runs/fast_diffuse
seed: 1
data:
  goniometer: [../data/white_paint/goniometer_scalar.csv, ../data/white_paint/goniometer_mueller.csv]
  dhr: {path: ../data/white_paint/dhr.txt, format: two-column, theta_i_deg: 8, specular_included: true, t1_reference: false}
model:
  preset: priest_germer
  options: {specular: false, bulk: [lambertian]}
parameters:
  rho_L: {prior: uniform, lower: 0.0, upper: 1.0}
fit:
  likelihood: {dhr: none, bound: false}
  sampler: {max_steps: 300, check_every: 100, nwalkers: 12}
  n_check_draws: 2
spectral: {approach: recommend}
export: {enabled: true}
scenes:
  - {name: mirror, kind: mirror_sphere, effects: [sky], polarization: stokes, wavelengths_um: [0.6328], size: 48}
