<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS 2.14: data sharing for every writer and reader whose type allows it (a plain, bounded type such as
     std_msgs/Float64), for bench/probe_wakes.py.  rmw_fastrtps turns data sharing off unless
     RMW_FASTRTPS_USE_QOS_FROM_XML=1 -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="data_sharing_writer" is_default_profile="true">
      <qos><data_sharing><kind>AUTOMATIC</kind></data_sharing></qos>
    </data_writer>
    <data_reader profile_name="data_sharing_reader" is_default_profile="true">
      <qos><data_sharing><kind>AUTOMATIC</kind></data_sharing></qos>
    </data_reader>
  </profiles>
</dds>
