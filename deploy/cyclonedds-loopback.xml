<?xml version="1.0" encoding="UTF-8"?>
<!-- qcar's default Cyclone DDS configuration: every packet stays on the
     loopback interface. It is compiled into every qcar program as the
     default, so a process started without configuration behaves the same.
     Unicast discovery to 127.0.0.1, no multicast, automatic participant
     indices (at most 100 processes per domain on this host), and a 1 s
     participant lease so that a vanished process is noticed quickly. SPDP
     is re-sent every second: a participant that missed a peer's first
     announcement (both starting at once) finds it within a second. -->
<CycloneDDS><Domain id="any">
  <General>
    <Interfaces><NetworkInterface name="lo"/></Interfaces>
    <AllowMulticast>false</AllowMulticast>
  </General>
  <Discovery>
    <ParticipantIndex>auto</ParticipantIndex>
    <MaxAutoParticipantIndex>100</MaxAutoParticipantIndex>
    <Peers><Peer address="127.0.0.1"/></Peers>
    <LeaseDuration>1s</LeaseDuration>
    <SPDPInterval>1s</SPDPInterval>
  </Discovery>
  <!-- qcar waits for acknowledgements itself where they matter. Without
       this, deleting a writer that a dead peer never acknowledged blocks
       for the default 1 s, which delays every exit after a crash. -->
  <!-- Acknowledgements and repairs within a millisecond, not Cyclone's
       default 100 ms heartbeat and 100 ms NACK delay (the values of
       cyclonedds-multihost.xml). A run's start-up and teardown wait for
       them: a `qcar run` of 1 ms took about 0.30 s with the defaults,
       0.06 s with these; a transient-local sample (the run configuration)
       reached a late reader up to 100 ms later. Heartbeats are sent only
       while data is unacknowledged, and the lockstep's own steps got no
       slower (bench/lockstep_vs_ddsperf.sh). -->
  <Internal>
    <WriterLingerDuration>50ms</WriterLingerDuration>
    <HeartbeatInterval min="1ms" minsched="1ms" max="10ms">1ms</HeartbeatInterval>
    <NackDelay>1ms</NackDelay>
    <AutoReschedNackDelay>10ms</AutoReschedNackDelay>
  </Internal>
</Domain></CycloneDDS>
