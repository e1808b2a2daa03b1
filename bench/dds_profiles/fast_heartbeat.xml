<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS 2.14: writers' periodic heartbeat every 0.1 s (default 3 s), for bench/probe_wakes.py -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="fast_heartbeat" is_default_profile="true">
      <times><heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod></times>
    </data_writer>
  </profiles>
</dds>
