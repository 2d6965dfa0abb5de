"""sim_excavator publishes the virtual excavator's oil temperature (issue 14), on real DDS (localhost): one
sensor_msgs/Temperature per joint state, with the joint state's stamp; a warm machine stays at its thermostat."""

from __future__ import annotations

import numpy as np
from sensor_msgs.msg import Temperature
from test_sim_excavator import RELIABLE, SimRig, V

from exact.data import bagio, schema


def test_oil_temperature_is_published_with_every_joint_state():
    r = SimRig(valve_model='realistic', lockstep=True)
    try:
        oil: list[Temperature] = []
        r.test.create_subscription(Temperature, r.topic(schema.OIL_TEMPERATURE), oil.append, RELIABLE)
        r.wait(lambda: r.node._oil_pub.get_subscription_count() > 0, 'the oil-temperature subscription')
        r.lockstep_valves(V, 6)
        last = bagio.stamp_seconds(r.joints[-1])
        r.wait(lambda: oil and bagio.stamp_seconds(oil[-1]) == last, 'the last step\'s oil temperature')
        # the initial state may go out before the oil subscription matched; every step's state after it has both
        assert len(r.joints) == 7 and len(oil) in (6, 7)
        assert [bagio.stamp_seconds(m) for m in oil[-6:]] == [bagio.stamp_seconds(m) for m in r.joints[-6:]]
        assert {m.temperature for m in oil} == {50.0} and oil[0].header.frame_id == schema.FRAME_BASE
        assert r.node.machine.sim.oil_temperature == 50.0
        assert np.isfinite([m.temperature for m in oil]).all()
    finally:
        r.close()
