"""Cohesive paste between grains (DESIGN §3, the paper's §2.2).

``network`` builds the bonded pairs from a Delaunay triangulation of the grain centres (setup
only); ``parameters`` places the cohesion points of every pair and sets the stiffnesses, dampers
and breakage thresholds of its interactions.
"""
