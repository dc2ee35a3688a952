<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS settings of the bifmorph nodes (ros/node_main.py loads this file
  unless FASTRTPS_DEFAULT_PROFILES_FILE or FASTDDS_DEFAULT_PROFILES_FILE names
  another one). A rig driver that replaces the plant should load it too.

  heartbeatPeriod: a reliable writer announces what it holds every period, and
  only then does a reader that missed messages (a recorder stalled by a loaded
  machine; the shared-memory port queue holds 512) ask for them again. At
  Fast DDS's 3 s, the end of a run was lost when the writers stopped sooner
  after the stall; at 0.1 s the recorder has it back before the stopping
  nodes stop waiting for it (ros/node_main.py: wait_for_readers).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="bifmorph_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
