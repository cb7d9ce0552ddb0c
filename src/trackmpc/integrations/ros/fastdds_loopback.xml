<?xml version="1.0" encoding="UTF-8" ?>
<!--
  trackmpc: Fast DDS participant profile that keeps all DDS traffic on this machine.

  One UDPv4 transport whose interface white list holds only the loopback address, and the
  built-in transports (the default UDPv4 on every interface and shared memory) switched off, so
  every participant's unicast sockets bind to 127.0.0.1 and it sends on the loopback interface
  only.  Used together with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (see trackmpc.ros.env).
  Schema: fastRTPS_profiles.xsd of Fast DDS 2.14 (ROS 2 Jazzy).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>trackmpc_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="trackmpc_loopback_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>trackmpc_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
