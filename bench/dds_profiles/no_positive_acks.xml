<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS 2.14: readers send no positive acknowledgement (a writer counts a sample acknowledged 1 s after it
     sent it), for bench/probe_wakes.py -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="no_positive_acks_writer" is_default_profile="true">
      <qos><disablePositiveAcks><enabled>true</enabled><duration><sec>1</sec></duration></disablePositiveAcks></qos>
    </data_writer>
    <data_reader profile_name="no_positive_acks_reader" is_default_profile="true">
      <qos><disablePositiveAcks><enabled>true</enabled></disablePositiveAcks></qos>
    </data_reader>
  </profiles>
</dds>
