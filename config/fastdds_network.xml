<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profile for a graph spread over several hosts (launch scripts' `--network`).

     Like config/fastdds.xml, processes on one host exchange samples through shared memory
     with a 64 MiB segment (a 640x480 rgb8 frame is 921,600 bytes; the default 512 KiB
     segment would send it as UDP fragments; config/fastdds.xml says why 64 MiB). Unlike it, UDPv4 is not bound to 127.0.0.1:
     with no interface whitelist it listens and sends on every interface of the host, so
     participants on other hosts (discovery: ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET, multicast)
     reach each other. Anyone on those networks can then command the arm.
     Use: export FASTDDS_DEFAULT_PROFILES_FILE=<path of this file> (the launch scripts do with
     `--network`). -->
<profiles xmlns="http://www.eprosima.com">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>shm_frames</transport_id>
      <type>SHM</type>
      <segment_size>67108864</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>udp_all_interfaces</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="softarm_network" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>shm_frames</transport_id>
        <transport_id>udp_all_interfaces</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
