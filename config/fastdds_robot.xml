<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS transports for a robot (the default of launch/vibes.launch.py and `vibes launch`):
  shared memory with large segments between the graph's processes on one host, and UDPv4 on every
  interface between hosts (a laptop watching the compensated stream, nodes on a second
  computer). The profile sets no locators and no peers: rmw_fastrtps applies
  ROS_AUTOMATIC_DISCOVERY_RANGE (unset or SUBNET: multicast discovery on the attached networks;
  LOCALHOST: this host only; OFF: none) and ROS_STATIC_PEERS (unicast discovery of the hosts
  named, for networks without multicast) on top of it. Tests and benchmarks keep to loopback with
  config/fastdds_local.xml.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>vibes_shm</transport_id>
      <type>SHM</type>
      <!-- Fast DDS's default segment is 512 KiB: megabyte event messages need a larger one. -->
      <segment_size>67108864</segment_size>
      <!-- Whole event messages per shared-memory buffer: the default 65500 bytes would split
           a megabyte cloud into 16 fragments, each copied and reassembled (a third more CPU). -->
      <maxMessageSize>16777216</maxMessageSize>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>vibes_udp</transport_id>
      <type>UDPv4</type>
      <!-- A static peer is probed on this many participant ports (Fast DDS's default: 4); each
           ROS process is one participant, and one host runs the graph's five or six. -->
      <maxInitialPeersRange>32</maxInitialPeersRange>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="vibes_robot" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>vibes_shm</transport_id>
        <transport_id>vibes_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
