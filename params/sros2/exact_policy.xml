<?xml version="1.0" encoding="UTF-8"?>
<!-- SROS2 access policy for the ExACT onboard graph (docs/safety.md). Only act_policy may publish valve commands,
     only can_bridge may publish its status and RC commands; the bridge's services are callable by the operator's
     console enclave only. Use with a ROS 2 install built with DDS security (not the PyPI wheels). -->
<policy version="0.2.0" xmlns:xi="http://www.w3.org/2001/XInclude">
  <enclaves>
    <enclave path="/exact/can_bridge">
      <profiles>
        <profile ns="/" node="can_bridge">
          <topics subscribe="ALLOW"><topic>excavator/valve_cmd</topic></topics>
          <topics publish="ALLOW"><topic>can_bridge/status</topic><topic>rc/valve_cmd</topic><topic>diagnostics</topic><topic>rosout</topic></topics>
          <services reply="ALLOW"><service>can_bridge/*</service></services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/exact/act_policy">
      <profiles>
        <profile ns="/" node="act_policy">
          <topics subscribe="ALLOW"><topic>excavator/joint_states</topic><topic>camera/front/preprocessed</topic><topic>elevation/dig</topic><topic>elevation/dump</topic></topics>
          <topics publish="ALLOW"><topic>excavator/valve_cmd</topic><topic>excavator/joint_target</topic><topic>exact/action_chunk</topic><topic>act_policy/status</topic><topic>diagnostics</topic><topic>rosout</topic></topics>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/exact/operator_console">
      <profiles>
        <profile ns="/" node="operator_console">
          <topics subscribe="ALLOW"><topic>can_bridge/status</topic><topic>diagnostics</topic></topics>
          <services request="ALLOW"><service>can_bridge/*</service></services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
