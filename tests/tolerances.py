"""The one place for test tolerances, each with its reason."""

# Closed-form reimplementation of the same formulas as SCATMECH: only round-off separates them.
FRESNEL_ABS = 1e-12  # issue #2: Fresnel Mueller matrices to 1e-12 absolute
BRDF_F00_REL = 1e-9  # issue #2: facet / shadowed facet F00 to 1e-9 relative
BRDF_NORM_ABS = 1e-9  # issue #2: normalized elements F_ij/F00 to 1e-9 absolute
D_NORMALIZATION = 1e-6  # issue #2: ∫ D cos θh dΩ = 1 to 1e-6
RECIPROCITY_REL = 1e-10  # identity of exact formulas; relative to max |F|
REALIZABILITY = 1e-10  # coherency eigenvalues ≥ −1e-10 · M00 (round-off)
JIT_EAGER_REL = 1e-12  # same arithmetic, possibly different fusion
GRAD_FD_REL = 1e-5  # central differences with h = 1e-6 relative: truncation ~1e-8..1e-6
# SCATMECH's Diffuse_Subsurface r_i uses a 0.2° rectangle rule; we use the exact r_i, so the
# ratio ours/SCATMECH is constant over geometry (to round-off) and equals the r_i correction.
SUBSURFACE_RATIO_SPREAD = 1e-12
