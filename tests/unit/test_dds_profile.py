"""The suite's Fast DDS discovery profile (pr_robot_runtime/dds.py): what it sets and when."""

import xml.etree.ElementTree as ET

from pr_robot_runtime.dds import DISCOVERY_PROFILE, PROFILES_VARS, use_discovery_profile

NS = {'dds': 'http://www.eprosima.com'}


def test_the_profile_is_the_default_participant_re_announcing_every_quarter_second():
    root = ET.parse(DISCOVERY_PROFILE).getroot()
    participants = root.findall('dds:profiles/dds:participant', NS)
    assert [p.get('is_default_profile') for p in participants] == ['true']
    period = participants[0].find(
        'dds:rtps/dds:builtin/dds:discovery_config/dds:leaseAnnouncement', NS)
    seconds = int(period.find('dds:sec', NS).text) + int(period.find('dds:nanosec', NS).text) * 1e-9
    assert seconds == 0.25


def test_it_is_used_only_when_no_profiles_file_is_named(tmp_path):
    env = {}
    assert use_discovery_profile(env) == str(DISCOVERY_PROFILE)
    assert env == {PROFILES_VARS[0]: str(DISCOVERY_PROFILE)}
    for name in PROFILES_VARS:
        own = {name: str(tmp_path / 'mine.xml')}
        assert use_discovery_profile(own) == str(tmp_path / 'mine.xml')
        assert own == {name: str(tmp_path / 'mine.xml')}, 'a user profile is never replaced'
    empty = {PROFILES_VARS[0]: ''}
    assert use_discovery_profile(empty) == str(DISCOVERY_PROFILE)
