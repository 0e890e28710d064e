# Impedance control with the nominal model's inverse dynamics along the reference as
# feedforward (examples/impedance.py): tau = K e + D de + M(q_ref) qdd_ref + c + g.
_target_: impedance.ImpedanceFeedforward
name: impedance
stiffness_nm_per_rad: {hip: 3000, knee: 2000, ankle: 1500}
damping_nms_per_rad: {hip: 100, knee: 60, ankle: 40}
