"""Fluid-sediment laws (SPEC section 3): modified Lennard-Jones repulsion and tanh friction.

Only the laws and their kernel exist so far; wiring them into coupled runs (sphere ghosts,
the coupled step, the buoyancy and settling studies) is issue 5's remaining work.
"""
