<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The graph's transport on one host: UDPv4 on the loopback interface only, discovery by unicast to 127.0.0.1,
  no shared memory.  rmw_fastrtps's own LOCALHOST range always adds Fast DDS's shared-memory transport, whose
  segments in /dev/shm outlive a SIGKILLed process: a new participant can then spin for ever opening a port, and
  a dead peer stalls its neighbours' reception (eProsima/Fast-DDS issues 1782, 5469).  The launcher and every
  msbs entry point load this profile (FASTRTPS_DEFAULT_PROFILES_FILE) with ROS_AUTOMATIC_DISCOVERY_RANGE at
  SYSTEM_DEFAULT, so rmw_fastrtps leaves the transports to it (msbs_ros/transport.py).
  Receive buffers of 4 MiB (the kernel caps the request at net.core.rmem_max): the default 208 KiB holds about
  20 ms of a recorder's 1 kHz topics, so a process that lost the CPU that long dropped datagrams, and a reliable
  writer then resent them.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>msbs_udpv4_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <receiveBufferSize>4194304</receiveBufferSize>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="msbs_udpv4_loopback" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>msbs_udpv4_loopback</transport_id>
        </userTransports>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator/>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
