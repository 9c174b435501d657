<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile of the pr-robot launcher's own participant
  (pr_robot_bringup.discovery): it re-announces itself every 0.25 s instead of Fast DDS's 3 s,
  so nodes that start after it find it at once. Its nodes keep Fast DDS's defaults. Used only
  when no FASTRTPS_DEFAULT_PROFILES_FILE / FASTDDS_DEFAULT_PROFILES_FILE is set.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="pr_robot_launcher" is_default_profile="true">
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
