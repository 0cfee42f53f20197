# The sample materials as one catalogue: pbrdf-fit batch configs/catalogues/sample.yaml
# (a local Dask cluster, one worker per core; --scheduler tcp://HOST:8786 for a real cluster).
name: sample_catalogue
output: ../../reports/catalogue
scheduler: null
workers: null
defaults: {}
materials:
  - ../white_paint.yaml
  - ../aluminium.yaml
  - ../black_lwir_paint.yaml
  - ../fast_diffuse.yaml
  - {config: ../fast_diffuse.yaml, name: fast_diffuse_seed2, overrides: {seed: 2}}
