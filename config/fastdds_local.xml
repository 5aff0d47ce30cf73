<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS transports for a graph on one machine: shared memory for the data (large event
  messages cross processes without UDP fragmentation) and UDP on 127.0.0.1 only, for discovery
  and for participants without shared memory. `vibes launch`, `vibes demo` and
  `vibes bench throughput` set FASTRTPS_DEFAULT_PROFILES_FILE to this file (unless it is set)
  and RMW_FASTRTPS_PUBLICATION_MODE=SYNCHRONOUS; with ros2 launch export both yourself.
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
