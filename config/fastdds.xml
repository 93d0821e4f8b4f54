<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of the processes bringup and force_control.launch.py start
  (piezo_force_control/fastdds_profile.py says why; a FASTRTPS_DEFAULT_PROFILES_FILE
  of your own is used instead). Only Fast DDS (rmw_fastrtps_cpp) reads it.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <!-- Every participant announces itself every 0.25 s (Fast DDS: 3 s after the first 0.5 s),
       so a process started after it finds it within 0.25 s. -->
  <participant profile_name="piezo_force_control" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>250000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <!-- /diagnostics, which a node waits for at its exit (wait_for_all_acked), asks for
       acknowledgements every 50 ms (Fast DDS: every 3 s, and 2.14 sends none when the wait
       begins). -->
  <data_writer profile_name="/diagnostics">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>50000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
