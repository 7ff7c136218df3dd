<?xml version="1.0" encoding="UTF-8"?>
<!-- Loopback as server/dds/cyclonedds-loopback.xml, tuned for camera images (live_bench, docs/hardware.md):
     64 kB datagrams and fragments instead of Cyclone's 14720 B / 1344 B (a 640x480 bgr8 image is
     ~15 datagrams instead of ~690) and 8 MB socket buffers (the kernel caps them at net.core.rmem_max). -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="lo"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <MaxMessageSize>65500B</MaxMessageSize>
      <FragmentSize>65000B</FragmentSize>
    </General>
    <Internal>
      <SocketReceiveBufferSize min="default" max="8MB"/>
      <SocketSendBufferSize min="default" max="8MB"/>
    </Internal>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>60</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
