"""Coupled SPH-DEM simulator for fluid-sediment interaction.

Subpackages: ``scene`` (TOML scenes), ``dem`` (DEM backends), ``studies`` (accuracy-cost
studies), ``bench`` (benchmarks); ``effects`` declares the named effects.
"""
__version__ = "0.1.0"
