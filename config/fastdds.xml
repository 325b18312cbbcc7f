<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profile for camera frames between processes on this host.

     A 640x480 rgb8 frame is 921,600 bytes; Fast DDS's default shared-memory segment is
     512 KiB, so such a frame falls back to UDP in 64 KiB fragments, and best-effort images
     (softarm_msgs.qos.IMAGE) lose most of them (measured by softarm_control.bench.detector).
     A 16 MiB segment carries them through shared memory. UDPv4, on the loopback interface
     only, stays for discovery and for participants without shared memory.
     Use: export FASTDDS_DEFAULT_PROFILES_FILE=<path of this file>. -->
<profiles xmlns="http://www.eprosima.com">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>shm_frames</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>udp_localhost</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>   <!-- nobody on the LAN reaches this graph -->
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="softarm_default" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>shm_frames</transport_id>
        <transport_id>udp_localhost</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
