<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS (2.14, as shipped with ROS 2 Jazzy) default participant profile:
  keep every byte of DDS traffic on this host.

  * Builtin transports are disabled; the participant gets exactly two user
    transports: shared memory (SHM, same-host data path) and UDPv4 restricted
    to the loopback interface with the 2.14 <interfaces><allowlist> syntax
    (the older <interfaceWhiteList><address>127.0.0.1</address> is still
    accepted by 2.14 but deprecated; both appear in the 2.14 XSD).
  * Discovery is unicast only: metatraffic unicast locator 127.0.0.1, no
    metatraffic multicast locators, initial peers 127.0.0.1 (participant ids
    0..31 are probed, maxInitialPeersRange=32, same value rmw_fastrtps uses).
  * User data goes through the loopback socket too (defaultUnicastLocatorList:
    udpv4 127.0.0.1), not through shared memory, although SHM costs a few per
    cent less CPU per period (docs/speed.md, alternated in one session). With
    user data in shared memory, a node killed by SIGKILL made a survivor's Fast
    DDS 2.14 crash when it closed its participant: the recorder (SIGSEGV in
    SharedMemChannelResource::release, on a port segment already unmapped) and
    a test's probe node (in destroy_node), seen in the crash tests. The SHM
    transport stays declared (it maps the participant's segment, nothing more).
  * Fast DDS 2.14 reads FASTRTPS_DEFAULT_PROFILES_FILE; FASTDDS_DEFAULT_PROFILES_FILE
    is the 3.x name. iasbrr_bringup.dds.localhost_env() sets both.

  Observed on this machine (lo 127.0.0.1 + eth0 192.0.2.2), two rclpy processes
  with this profile, RMW_IMPLEMENTATION=rmw_fastrtps_cpp and
  ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT: they discover each other and
  exchange messages in < 0.3 s; every UDP socket of both processes
  (/proc/net/udp via /proc/<pid>/fd) is bound to 127.0.0.1 (discovery and user
  unicast ports, one sender socket, and one receiver on port 7000+), and
  strace shows sendto() only to 127.0.0.1 - no multicast at all.

  Do NOT combine this profile with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST:
  Jazzy's rmw_fastrtps then appends its own, unrestricted UDPv4 transport (and
  a second SHM one) to the profile's transports, and the process gets extra
  sender sockets bound to 0.0.0.0 and 192.0.2.2. SUBNET (the default when the
  variable is unset) adds 239.255.0.1 to the initial peers (multicast sent via
  IP_MULTICAST_IF=127.0.0.1, so it stays on lo, but it is still multicast).
  SYSTEM_DEFAULT leaves the transports to this file.

  Empty locator lists (<metatrafficMulticastLocatorList/>) are rejected by the
  2.14 parser. If this file fails to parse, Fast DDS logs an XMLPARSER error and silently
  falls back to its defaults (all interfaces + multicast): tests/test_dds_env.py
  checks the socket bindings for exactly that reason.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>iasbrr_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>iasbrr_udp_loopback</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <interfaces>
          <allowlist>
            <interface name="127.0.0.1"/>
          </allowlist>
        </interfaces>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="iasbrr_localhost_participant" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>iasbrr_shm</transport_id>
          <transport_id>iasbrr_udp_loopback</transport_id>
        </userTransports>
        <builtin>
          <!-- Nodes of a run start within a second or two of each other: announce often at
               first so that every pair discovers the other in well under a second, instead of
               waiting for the 3 s periodic announcement after missing the first ones. -->
          <discovery_config>
            <initialAnnouncements>
              <count>40</count>
              <period><sec>0</sec><nanosec>100000000</nanosec></period>
            </initialAnnouncements>
          </discovery_config>
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <!-- No metatrafficMulticastLocatorList: Fast DDS only adds its default
               multicast locator when BOTH metatraffic lists are empty, and an
               empty <metatrafficMulticastLocatorList/> is a parse error. -->
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
        <defaultUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </defaultUnicastLocatorList>
      </rtps>
    </participant>
    <!-- Lockstep runs wait on every sample: a sample that needs repair must not wait for the
         default 3 s heartbeat. Writers announce every 20 ms and answer NACKs at once. -->
    <data_writer profile_name="iasbrr_writer" is_default_profile="true">
      <times>
        <initialHeartbeatDelay><sec>0</sec><nanosec>1000000</nanosec></initialHeartbeatDelay>
        <heartbeatPeriod><sec>0</sec><nanosec>20000000</nanosec></heartbeatPeriod>
        <nackResponseDelay><sec>0</sec><nanosec>0</nanosec></nackResponseDelay>
      </times>
    </data_writer>
    <data_reader profile_name="iasbrr_reader" is_default_profile="true">
      <times>
        <initialAcknackDelay><sec>0</sec><nanosec>1000000</nanosec></initialAcknackDelay>
        <heartbeatResponseDelay><sec>0</sec><nanosec>0</nanosec></heartbeatResponseDelay>
      </times>
    </data_reader>
  </profiles>
</dds>
