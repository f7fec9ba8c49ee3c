"""Compiled numerical kernels (numba). No xarray, files or plotting here."""
