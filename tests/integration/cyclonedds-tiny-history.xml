<?xml version="1.0" encoding="UTF-8"?>
<!-- The loopback configuration with a writer history that throttles after a
     few hundred bytes of unacknowledged data: a participant's writes then
     find the history full now and then, and must hold them back (in order)
     rather than block Cyclone's receive thread. Used by
     Distributed.FullWriterHistoryHoldsWritesBackAndEqualsInProcess. -->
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
  <Internal>
    <WriterLingerDuration>50ms</WriterLingerDuration>
    <Watermarks>
      <WhcAdaptive>false</WhcAdaptive>
      <WhcHigh>300B</WhcHigh>
      <WhcHighInit>300B</WhcHighInit>
      <WhcLow>100B</WhcLow>
    </Watermarks>
  </Internal>
</Domain></CycloneDDS>
