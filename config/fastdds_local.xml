<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS transports for a graph on one machine, nothing beyond loopback: shared memory for
  the data (large event messages cross processes without UDP fragmentation) and UDP on 127.0.0.1
  only, for discovery and for participants without shared memory. For tests and benchmarks:
  `vibes demo` and `vibes bench throughput` use it, and so do `vibes launch` and
  `ros2 launch vibes_ros vibes.launch.py` when given the transport local (their default is
  config/fastdds_robot.xml).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>vibes_shm</transport_id>
      <type>SHM</type>
      <segment_size>67108864</segment_size>
      <!-- Whole event messages per shared-memory buffer: the default 65500 bytes would split
           a megabyte cloud into 16 fragments, each copied and reassembled (a third more CPU). -->
      <maxMessageSize>16777216</maxMessageSize>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>vibes_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="vibes_local" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>vibes_shm</transport_id>
        <transport_id>vibes_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
