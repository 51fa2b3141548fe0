"""lar_sim: statics and dynamics of the multi-tethered aerostat of the Large Adaptive Reflector.

After X. Zhao, "Statics and Dynamics Simulation of a Multi-Tethered Aerostat System", M.A.Sc.
thesis, University of Victoria, 2004 (supervisor M. Nahon). The physics (this package minus
its ``nodes`` module) imports and runs without rclpy.
"""

__version__ = "0.1.0"
