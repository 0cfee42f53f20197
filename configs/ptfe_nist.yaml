# NIST sintered PTFE (issue #19): the recommended physical model for the full Mueller BRDF at all
# four laser lines (0.351, 0.532, 0.633, 1.064 µm). Needs ../shared/data beside the project.
#
# Model: a rough GGX facet surface (index n, k; Smith shadowing) over a forward-scattering
# Henyey–Greenstein half-space with its own bulk index n_b (subsurface_hg: exact single scattering
# plus a similarity/H-function multiple-scattering part, Fresnel transmission in and out at n_b).
# The facet and volume lobes no longer share one index. The physical bound r0 + |r⃗| ≤ 1 is
# enforced on the continuum of θ (the exchange loop adds the worst angles until the accurate
# T2/T3 pass). Fidelity against NIST's held-out data and the baseline model:
# reports/fidelity.md (benchmarks/ptfe_fidelity.py).
#
# The Spectralon sphere spectrum (the maker's 8°/hemispherical calibration; sintered PTFE, the same
# material family but not the same sample) gives the spectral gains and the recommender's sphere
# check (measured: approach I, sphere χ²/n 21.1, max |Δ| 0.025 at 0.853 µm). Being another sample,
# it is neither fitted (dhr: none) nor T1's reference (t1_reference: false): the run says "T1 not
# computed" and why. With no sphere of the NIST sample itself, this material has no T1.
# T0: PTFE's literature index, n 1.30–1.38 (visible to near IR), k ≤ 1e-3, for the surface n, k.
# MAP-only profile; sampler: {...} adds the posterior. The MAP sits on the physical bound (70°)
# and n on its prior bound, so use independence_t: its t proposes the bound's slack in log, its
# walkers start from the Laplace approximation, and the four lines (nothing shared) are sampled
# per wavelength block. Measured: 0.532 µm alone converged at 1,400 steps (R-hat 1.00997, 32
# walkers, 319 s of sampling; before: 4,000 steps, R-hat 1.044); the four lines with
# {moves: independence_t, nwalkers: 16, adapt_steps: 200, max_seconds: 600} converged in 611 s
# end to end (MAP 118 s, 2,100 steps in 377 s, max R-hat 1.009, min bulk ESS 1,218; the MAP is
# the mode: the best posterior draw lies 4.8 nats below it; reports/performance.md). Not auto: its HMC pilot costs ~6 s per step on this model before it
# decides.
#
# Measured end to end (benchmarks/ptfe_nist_run.py -> reports/benchmarks/ptfe_nist_run.json): 149 s
# on 2 cores (144 compilations, all persistent-cache hits), the MAP 116 s of it (173 s with 91
# hits before the subsurface term's 2x; 27 min before the escape integral's rewrite): it separates by wavelength
# (nothing is shared) and the exchange loop re-solves once with 68° added; T2/T3 pass (0.99945 and
# 0.900 at 71.8°), held-out rms log F00 0.0279 and elements 0.0278 on NIST's random set, approach I.
# T0 FAILS at every line: the data put the facet
# n on 1.0001, k ≈ 0.17–0.20 and n_b ≈ 1.03–1.05, far from PTFE's index (the measurement prefers
# them by 32,924 nats at 0.532 µm, reports/fidelity.md), so the run exits 1 and refuses the export.
# For a material with PTFE's index, hold n and n_b to [1.30, 1.38] and k to [0, 1e-3]: at 0.532 µm
# that fit passes T0, T2 and T3 at held-out 0.0442 (the other lines not yet measured).
name: ptfe_nist
output: ../reports/runs/ptfe_nist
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
  n: {prior: uniform, lower: 1.0001, upper: 2.5}
  k: {prior: uniform, lower: 0.0, upper: 0.5}
  alpha: {prior: log_uniform, lower: 0.01, upper: 2.0}
  n_b: {prior: uniform, lower: 1.0001, upper: 2.5}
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
