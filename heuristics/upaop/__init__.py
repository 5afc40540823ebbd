"""UPAOP, the hover stage: hover points and powers minimising (-f1, f2)."""

from ._placements import PLACEMENTS, grid_layout, kmeans_centres, place, place_kmeans, place_random, place_uniform

__all__ = ["PLACEMENTS", "grid_layout", "kmeans_centres", "place", "place_kmeans", "place_random",
           "place_uniform"]
