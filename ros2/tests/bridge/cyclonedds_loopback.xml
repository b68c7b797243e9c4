<?xml version="1.0" encoding="UTF-8" ?>
<!-- CycloneDDS (inside the bridge) confined to loopback; the plugin adds AllowMulticast
     false, ParticipantIndex auto and the localhost peer itself when
     ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. -->
<CycloneDDS>
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="lo"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
