# Plant family for robust training (issue 13): `exact generate --plant-family realistic` records each demonstration
# on its own machine, drawn from these ranges around the realistic plant (exact/hydraulics/family.py).
# The ranges are those of excavators of this class that the stand-in machines of params/plants/ sample: a new
# machine to one with 10 000 h, warm to cold oil (15 degC), pumps from 330 to 520 L/min.
#   delay        +-: pilot valves and hoses from electro-hydraulic (0.1 s) to worn (0.35 s)     [s]
#   lag          x : spool time constant 0.075-0.26 s                                          [-]
#   dead_zone    +-: spool overlap per valve, new to worn (each valve wears on its own)         [fraction of full]
#   speed        x : top speeds, a cold or worn machine to a stronger one; the flow limits with them
#   pump         = : pump flow                                                                  [L/min]
# Beyond it: a load on one joint only (heavy_bucket's boom), cylinder leakage (leaky_boom): not drawn.
name: realistic_family
base: realistic
draws:
  - {name: delay, effect: delay, param: delay_s, op: add, range: [-0.1, 0.15]}
  - {name: lag, effect: lag, param: tau_s, op: scale, range: [0.5, 1.75]}
  - {name: dead_zone, effect: dead_zone, param: width, op: add, range: [-0.05, 0.07], per: joint}
  - {name: speed, effect: base, param: [a, b], op: scale, range: [0.7, 1.1]}
  - {name: flow_limit, effect: saturation, param: max_speed, op: scale, like: speed}
  - {name: pump, effect: flow_sharing, param: pump_lpm, op: set, range: [330.0, 520.0]}
