"""Grain geometry: polygon mass properties and constructors (numpy), wall smoothing (shapely)."""
