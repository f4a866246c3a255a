<?xml version="1.0" encoding="UTF-8"?>
<!--
  The Fast DDS participant of the stream process (primary_controller's torque stream): UDPv4 on
  127.0.0.1 only, and no shared-memory transport.

  Why: rmw_fastrtps in ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST always adds Fast DDS 2.14's
  shared-memory transport, and the first send to a new reader opens that reader's port under the
  writer's lock; the port's health check sleeps (up to ~1 s) until the reader process answers,
  which held the 1 kHz stream ~333 ms when a reader joined on a loaded machine; over UDP a send
  does not wait for the reader's process. By default (PRIMARY_CONTROLLER_STREAM_TRANSPORT unset
  or udp_loopback in the controller's environment; shm: rmw_fastrtps' own set-up instead), the
  stream process starts with this profile and discovery range SYSTEM_DEFAULT (so that
  rmw_fastrtps applies the profile as it is), then proves that every
  socket it bound is on the loopback interface, or refuses to stream (control/loopback.py).
  Readers in LOCALHOST mode announce UDP locators on 127.0.0.1 too: they match over UDP.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>loopback_udp</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="stream" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports><transport_id>loopback_udp</transport_id></userTransports>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
        <defaultUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </defaultUnicastLocatorList>
      </rtps>
    </participant>
  </profiles>
</dds>
