"""Batch fitting of a material catalogue on Dask distributed (``pbrdf-fit batch``).

:func:`load_catalogue` / :func:`catalogue_from_configs` resolve the materials and key each by a
hash of its configuration and input files; :func:`run_batch` runs them as Dask tasks on a local
cluster (default) or an existing scheduler, skipping finished ones, and writes the catalogue
summary.
"""

from .catalogue import Catalogue, Material, catalogue_from_configs, load_catalogue, material_key
from .engine import local_cluster, run_batch
from .task import run_material

__all__ = ["Catalogue", "Material", "load_catalogue", "catalogue_from_configs", "material_key",
           "run_batch", "run_material", "local_cluster"]
