"""Weakly compressible SPH (SPEC section 1): Gaussian kernel, continuity density, Monaghan
artificial viscosity, Tait equation of state, predictor-corrector leapfrog, adaptive step,
plane walls with mirrored ghosts and MLJ repulsion. Numba kernels over flat arrays."""
