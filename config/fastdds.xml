<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile for this project's graph (rmw_fastrtps_cpp), selected with
       export FASTDDS_DEFAULT_PROFILES_FILE=<this file>
     Why: camera frames (640x480 rgb8, 0.9 MB) exceed the default shared-memory segment
     (512 kB), so Fast DDS sends them as ~15 UDP fragments; with best-effort image QoS a
     loaded 2-core machine loses most of them (measured: 1.8-4.8 of 10 Hz received). A 16 MB
     shared-memory segment carries them whole (measured: 9.8 of 10 Hz under load 8).
     UDP stays on the loopback interface only: nobody on the LAN reaches the graph. -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>softarm_shm</transport_id>
        <type>SHM</type>
        <segment_size>16777216</segment_size>
        <maxMessageSize>16777216</maxMessageSize>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>softarm_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="softarm_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>softarm_shm</transport_id>
          <transport_id>softarm_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
