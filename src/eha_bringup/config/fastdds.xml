<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The Fast DDS profile every process of an EHA run gets (eha_bringup.system.dds_environment:
  FASTRTPS_DEFAULT_PROFILES_FILE, set by `eha run` and the launch file unless you set your
  own; export it yourself for `ros2 run`). rmw_fastrtps applies the ROS QoS of each writer
  on top of it.

  nackSupressionDuration: Fast DDS's default, 0, arms a timer on the writer's event thread
  for every sample sent to a reliable reader, so each publication also wakes that thread.
  With 20 ms the timer runs at most 50 times a second while samples flow; a NACK for a sample
  sent less than 20 ms ago is answered after that (a repair, which shared memory on one
  machine practically never needs, waits up to 20 ms longer). Measured (docs/performance.md):
  the processes layout in lockstep with the recorder 1.70x against 1.56x real time over
  twelve alternating pairs.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="eha_writer" is_default_profile="true">
      <times>
        <nackSupressionDuration>
          <sec>0</sec>
          <nanosec>20000000</nanosec>
        </nackSupressionDuration>
      </times>
    </data_writer>
  </profiles>
</dds>
