# Commissioning limits of the valve path (exact.bridge.limits). Read ONCE when the can_bridge process starts,
# checked against the maxima compiled into exact/bridge/limits.py (watchdog <= 0.25 s, envelope inside the DBC's
# 0..16380, ...). The node's parameters may only narrow these; nothing widens them at run time.
# On the machine this file is root-owned and changed only by the commissioning engineer, machine locked out.
envelope_min: [2190, 2190, 2190, 2190]          # [counts] swing, boom, stick, bucket; each in 0..8190
envelope_max: [14190, 14190, 14190, 14190]      # [counts] each in 8190..16380
slew_rate: [20000.0, 20000.0, 20000.0, 20000.0] # [counts/s] growth of |cmd - 8190|; 200 counts per 10 ms tick
watchdog_timeout_s: 0.2      # [s] an accepted command drives the valves at most this long after its receipt
max_stamp_age_s: 0.2         # [s] commands stamped longer ago at receipt are refused
max_future_s: 0.05           # [s] commands stamped further ahead are refused
rc_timeout_s: 0.2            # [s] RC frames older than this = RC lost = autonomy enable released
takeover_threshold: 1000     # [counts] an RC lever further than this from 8190 takes over from autonomy
