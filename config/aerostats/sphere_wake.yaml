# Vortex shedding from the spherical aerostat (lar_sim/physics/wake.py), chosen in a scenario by
# `aerostat.vortex_shedding: wake_oscillator`. Not in the thesis (Sections 4.2.9, 6.2 leave it as
# future work); every value names its source or how it was chosen.
strouhal: 0.2          # a sphere's shedding Strouhal number, St = f D / U ~ 0.2 (Achenbach 1974,
                       # J. Fluid Mech. 62; Sakamoto & Haniu 1990)
epsilon: 0.3           # Facchinetti, de Langre & Biolley (2004): the van der Pol parameter
coupling: 12.0         # Facchinetti et al. (2004): A of the acceleration coupling
# Calibrated (lar_sim.tools.viv.calibrate; checked by test/test_wake.py): the lift amplitude at
# which the tethered-sphere rig of lar_sim/tools/viv.py (triple_sphere.yaml's sphere on its
# 100 m leash from a fixed point, steady 10 m/s) oscillates across the flow by two diameters
# peak to peak, Govardhan & Williamson's (1997) tethered-sphere amplitude. Facchinetti et al.'s
# cylinder value is 0.3; with it the rig swings by 4 diameters.
lift_amplitude: 0.0956
inline_epsilon: 0.3    # as the cross-flow wake
inline_coupling: 12.0  # as the cross-flow wake
# In-line fluctuation amplitude: a fifth of the lift's, the ratio of the rms fluctuating drag to
# the rms fluctuating lift of bluff bodies in the subcritical range (Norberg 2003, J. Fluids
# Struct. 17, for the circular cylinder; no sphere data is at hand).
drag_amplitude: 0.019  # 0.2 x lift_amplitude
