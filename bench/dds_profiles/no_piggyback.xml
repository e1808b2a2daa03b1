<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS 2.14: writers send no heartbeat with their data (only the periodic one), for bench/probe_wakes.py -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="no_piggyback" is_default_profile="true">
      <qos><disable_heartbeat_piggyback>true</disable_heartbeat_piggyback></qos>
    </data_writer>
  </profiles>
</dds>
