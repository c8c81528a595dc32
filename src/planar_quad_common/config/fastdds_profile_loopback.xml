<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The graph's Fast DDS 3.x defaults when discovery is on loopback
  (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; planar_quad_common.dds_profile picks it): the writer
  profile of fastdds_profile.xml (50 ms heartbeats), and the participant's transports confined to loopback:
  shared memory, and UDPv4 allowed on 127.0.0.1 only, so every listening socket is bound to
  127.0.0.1 instead of the wildcard address (the builtin transports bind 0.0.0.0).
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>planar_quad_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>planar_quad_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaces><allowlist><interface name="127.0.0.1"/></allowlist></interfaces>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="planar_quad_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>planar_quad_shm</transport_id>
          <transport_id>planar_quad_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
    <data_writer profile_name="planar_quad_writer" is_default_profile="true">
      <times>
        <heartbeat_period>
          <sec>0</sec>
          <nanosec>50000000</nanosec>
        </heartbeat_period>
      </times>
    </data_writer>
  </profiles>
</dds>
