<?xml version="1.0" encoding="UTF-8"?>
<!-- Cyclone DDS on the loopback interface only: no multicast, discovery by unicast to 127.0.0.1.
     Used by the DDS tests and benchmarks (docs/dds.md); point robotd at it with
     "dds": {"config": "file:///path/to/cyclonedds-loopback.xml"} or CYCLONEDDS_URI. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="lo"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>60</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
