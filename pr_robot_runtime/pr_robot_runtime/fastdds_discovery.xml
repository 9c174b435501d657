<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile of the pr_robot suite (pr_robot_runtime.dds): every participant
  re-announces itself every 0.25 s instead of Fast DDS's 3 s. With
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST a participant that was already up learnt of a new one
  but the new one learnt of it only at its next periodic announcement, so endpoints matched
  0-3 s after a node started (pr-robot launch: discovery 2.6-2.8 s -> 0.03-0.06 s, measured).
  Used only when no FASTRTPS_DEFAULT_PROFILES_FILE / FASTDDS_DEFAULT_PROFILES_FILE is set.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="pr_robot_discovery" is_default_profile="true">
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
  </profiles>
</dds>
