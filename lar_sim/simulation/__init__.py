"""Simulation layer: the integrator and its step, the winches, one control period of stepping,
the linear stability of the sampled loop. Imports physics, statics and the control laws."""
