"""Physics building blocks: geometry, Fresnel, Mueller algebra, facet distributions, shadowing."""

from . import facets, fresnel, geometry, mueller, shadowing

__all__ = ["facets", "fresnel", "geometry", "mueller", "shadowing"]
