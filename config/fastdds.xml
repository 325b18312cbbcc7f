<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profile for camera frames between processes on this host.

     A 640x480 rgb8 frame is 921,600 bytes; Fast DDS's default shared-memory segment is
     512 KiB, so such a frame falls back to UDP in 64 KiB fragments, and best-effort images
     (softarm_msgs.qos.IMAGE) lose most of them (measured by softarm_control.bench.detector).
     A 64 MiB segment (72 frames) carries them through shared memory. It is that large
     because a camera subscriber that is SIGKILLed seems to leave buffers of the publisher's
     segment taken (eProsima/Fast-DDS#5469, open): with 16 MiB (18 frames) the simulator
     went on publishing but a new subscriber got no frame after 10 (once in the suite) or
     40 killed subscribers, though not in every run (another served 60); with 64 MiB, 200
     in a row were served. Measured with
     SOFTARM_KILLED_SUBSCRIBERS=200 pytest test/integration/test_faults.py -k twenty
     (2026-12-19). Pages are taken only as frames are written, so only the simulator fills
     its segment.
     UDPv4, on the loopback interface only, stays for discovery and for participants
     without shared memory.
     Use: export FASTDDS_DEFAULT_PROFILES_FILE=<path of this file>. -->
<profiles xmlns="http://www.eprosima.com">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>shm_frames</transport_id>
      <type>SHM</type>
      <segment_size>67108864</segment_size>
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
