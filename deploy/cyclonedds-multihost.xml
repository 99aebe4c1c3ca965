<?xml version="1.0" encoding="UTF-8"?>
<!-- Template for a run across several hosts: unicast discovery between
     the listed peers, no multicast. Each host sets, in its environment:
       QCAR_DDS_INTERFACE  the interface facing the other hosts (e.g. eth1)
       QCAR_PEER_1..QCAR_PEER_4  the addresses of the orchestrator's and
                           the participants' hosts (unused ones may repeat)
     and points qcar at this file: QCAR_DDS_CONFIG=/path/cyclonedds-multihost.xml
     or --dds-config. Peers default to 127.0.0.1. -->
<CycloneDDS><Domain id="any">
  <General>
    <Interfaces><NetworkInterface name="${QCAR_DDS_INTERFACE:-lo}"/></Interfaces>
    <AllowMulticast>false</AllowMulticast>
  </General>
  <Discovery>
    <ParticipantIndex>auto</ParticipantIndex>
    <MaxAutoParticipantIndex>100</MaxAutoParticipantIndex>
    <Peers>
      <Peer address="${QCAR_PEER_1:-127.0.0.1}"/>
      <Peer address="${QCAR_PEER_2:-127.0.0.1}"/>
      <Peer address="${QCAR_PEER_3:-127.0.0.1}"/>
      <Peer address="${QCAR_PEER_4:-127.0.0.1}"/>
    </Peers>
    <LeaseDuration>1s</LeaseDuration>
    <SPDPInterval>1s</SPDPInterval>
  </Discovery>
  <!-- qcar waits for acknowledgements itself where they matter. Without
       this, deleting a writer that a dead peer never acknowledged blocks
       for the default 1 s, which delays every exit after a crash. -->
  <!-- Lab networks lose packets. Reliable samples are then recovered by
       heartbeat and NACK; Cyclone's defaults (a 100 ms heartbeat, a 100 ms
       NACK delay) cost a lockstep run about 400 ms per step at 20 % loss,
       while these values cost about 5 ms (tests/integration/netns_packet_loss.sh).
       Heartbeats are sent only while data is unacknowledged. -->
  <Internal>
    <WriterLingerDuration>50ms</WriterLingerDuration>
    <HeartbeatInterval min="1ms" minsched="1ms" max="10ms">1ms</HeartbeatInterval>
    <NackDelay>1ms</NackDelay>
    <AutoReschedNackDelay>10ms</AutoReschedNackDelay>
  </Internal>
</Domain></CycloneDDS>
