# Real data: NIST's PTFE Mueller BRDF (regular grid, 0.351/0.532/0.633/1.064 µm) with the Spectralon
# 8°/hemispherical calibration spectrum as the sphere DHR (sintered PTFE, the same material family:
# expect a small real disagreement — the paper's test 4.1 on real data). Needs ../shared/data beside
# the project (a user checkout without it gets "data.goniometer: file ... does not exist" naming the
# line). A rough first surface over a polarized multiple-scattering bulk, constrained to DHR ≤ 1 and
# DoLP ≤ 1 up to 89.9° (an unconstrained Lambertian fit gives r0 + |r| = 1.26 there, see
# reports/benchmarks/fit_ptfe_map.json). MAP-only profile: the MAP takes minutes per wavelength.
name: ptfe_spectralon
output: ../reports/runs/ptfe_spectralon
seed: 0
data:
  goniometer: [../../shared/data/nist_ptfe_mueller_brdf/PTFE.data.csv]
  dhr: {path: ../../shared/data/spectralon_dhr/Spectralon_Num4.txt, format: two-column,
        wavelength_unit: nm, value_unit: fraction, theta_i_deg: 8, specular_included: true}
model:
  preset: priest_germer_shadowed
  options: {bulk: [polarized_bulk]}
parameters:
  n: {prior: uniform, lower: 1.1, upper: 2.0}
  k: {prior: uniform, lower: 0.0, upper: 0.1}
  sigma: {prior: log_uniform, lower: 0.02, upper: 2.0}
  rho_B: {prior: uniform, lower: 0.0, upper: 0.999}
fit:
  likelihood: {dhr: constraint}
  optimizer: {n_starts: 2, n_screen: 32}
  sampler: false
  n_check_draws: 0
spectral: {approach: recommend}
export: {enabled: true}
