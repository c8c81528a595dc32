<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The graph's Fast DDS defaults (planar_quad_common.dds_profile): every node of the project
  loads this file (Fast DDS 2.x: Humble, Jazzy; its element names are camelCase) unless
  FASTRTPS_DEFAULT_PROFILES_FILE or FASTDDS_DEFAULT_PROFILES_FILE names another one; Fast DDS 3.x
  (Kilted) loads fastdds_profile.xml, the same profile in 3.x element names.

  Reliable writers send a heartbeat every 50 ms instead of Fast DDS's 3 s. A reliable reader
  learns what it missed (a recorder starved of CPU, whose shared-memory port overflowed) only
  from a heartbeat, and the writer re-sends only what it still holds: with 3 s, a lockstep run
  ended before the repair and the recorder closed its bag without the missed commands.
  ROS QoS (history, depth, reliability, durability) is still set by each node.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <data_writer profile_name="planar_quad_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>50000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
