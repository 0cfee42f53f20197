# NIST sintered PTFE with PTFE's own index (the physical variant of configs/ptfe_nist.yaml; needs
# ../shared/data beside the project). Same model, data and checks; the surface n and the bulk n_b
# are held to PTFE's literature range 1.30-1.38 and k to [0, 1e-3] (T0's range), where the
# unconstrained fit puts n on 1.0001 and k near 0.2.
#
# Measured (benchmarks/ptfe_nist_run.py --config this file -> reports/benchmarks/
# ptfe_nist_physical_run.json: 153 s end to end on 2 cores with the compile cache warm, the MAP
# 126 s; 240 s the first time): PASS at all four lines, exported. T0 passes for n (1.372,
# 1.348, 1.345, 1.332 at 0.351/0.532/0.633/1.064 µm), k and n_b; T2 worst 0.999 at 54.15°
# (0.351 µm), T3 worst 0.963; approach I, whose sphere check is now χ²/n 1.32 (max |Δ| 0.0066
# at 0.853 µm; the unconstrained profile: 21.1). The price: held-out rms log F00 0.0442 and
# elements 0.0316 on NIST's random set (unconstrained: 0.0279 and 0.0278), and the data push
# k against 1e-3, n_b against 1.30 and omega_b against 1 at every line, which the run reports
# ("the model may be misspecified, or the prior too narrow"): with PTFE's index this model
# fits the measurement less well; what it buys is a material a scene simulator can trust to be
# PTFE-like in index as well as physical (T2/T3) everywhere. Each line's local runs end
# "stalled" (< 1e-3 nats gained over 50 evaluations) on the prior bounds. MAP-only, like
# ptfe_nist.yaml. With its sampler settings ({moves: independence_t, nwalkers: 16,
# adapt_steps: 200, max_seconds: 600}; benchmarks/ptfe_nist_run.py --config this file
# --posterior independence_t ...): PASS (MAP and 16/16 draws), green — the posterior converged
# at 1,500 steps (max R-hat 1.009, min bulk ESS 1,501), the MAP is its mode (the best draw 6.5
# nats below), 525 s end to end (MAP 131 s, sampling 266 s).
name: ptfe_nist_physical
output: ../reports/runs/ptfe_nist_physical
seed: 0
data:
  goniometer: [../../shared/data/nist_ptfe_mueller_brdf/PTFE.data.csv]
  held_out: [../../shared/data/nist_ptfe_mueller_brdf/PTFE.data.random.csv]
  dhr: {path: ../../shared/data/spectralon_dhr/Spectralon_Num4.txt, format: two-column,
        wavelength_unit: nm, value_unit: fraction, theta_i_deg: 8, specular_included: true,
        t1_reference: false}
model:
  preset: ggx_smith
  options: {bulk: [subsurface_hg]}
parameters:
  n: {prior: uniform, lower: 1.30, upper: 1.38}
  k: {prior: uniform, lower: 0.0, upper: 0.001}
  alpha: {prior: log_uniform, lower: 0.01, upper: 2.0}
  n_b: {prior: uniform, lower: 1.30, upper: 1.38}
  omega_b: {prior: uniform, lower: 0.0, upper: 1.0}
  g_hg: {prior: uniform, lower: -0.95, upper: 0.95}
fit:
  likelihood: {dhr: none, use_elements: true}
  optimizer: {n_starts: 4}
  sampler: false
  n_check_draws: 0
spectral: {approach: recommend}
export: {enabled: true}
index_literature: {n: [1.30, 1.38], k: [0.0, 0.001]}
