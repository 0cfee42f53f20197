# Sample flat black LWIR paint (data/black_lwir_paint; truth in data/README.md): Torrance–Sparrow
# facets over a Lambertian, fitted at the MWIR and LWIR laser lines, interpolated between them
# against the sphere spectrum. Emission polarization (T3) is the test that matters for this one.
name: black_lwir_paint
output: ../reports/runs/black_lwir_paint
seed: 0
data:
  goniometer: [../data/black_lwir_paint/goniometer_mueller.csv, ../data/black_lwir_paint/goniometer_scalar.csv]
  wavelengths: [3.39, 10.6]
  dhr: {path: ../data/black_lwir_paint/dhr.txt, format: two-column, theta_i_deg: 8, specular_included: true}
model:
  preset: torrance_sparrow
  options: {}
parameters:
  n: {prior: uniform, lower: 1.2, upper: 2.5}
  k: {prior: uniform, lower: 0.0, upper: 1.0}
  alpha: {prior: log_uniform, lower: 0.02, upper: 1.5, shared: true}
  rho_L: {prior: uniform, lower: 0.0, upper: 0.5}
fit:
  likelihood: {dhr: data}
  optimizer: {n_starts: 3, n_screen: 32}
  sampler: {max_steps: 600, check_every: 100}
  n_check_draws: 3
spectral: {approach: recommend}
export: {enabled: true}
