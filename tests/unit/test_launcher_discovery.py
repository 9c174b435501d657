"""The launcher's Fast DDS announcement profile (pr_robot_bringup/discovery.py): what it sets,
when, and that the environment is given back."""

import xml.etree.ElementTree as ET

from pr_robot_bringup.discovery import ANNOUNCE_PROFILE, PROFILES_VARS, announcing_often

NS = {'dds': 'http://www.eprosima.com'}


def test_the_profile_is_the_default_participant_re_announcing_every_quarter_second():
    root = ET.parse(ANNOUNCE_PROFILE).getroot()
    participants = root.findall('dds:profiles/dds:participant', NS)
    assert [p.get('is_default_profile') for p in participants] == ['true']
    period = participants[0].find(
        'dds:rtps/dds:builtin/dds:discovery_config/dds:leaseAnnouncement', NS)
    seconds = int(period.find('dds:sec', NS).text) + int(period.find('dds:nanosec', NS).text) * 1e-9
    assert seconds == 0.25


def test_it_is_set_only_inside_the_block_and_never_replaces_a_users_file(tmp_path):
    env = {'OTHER': 'x'}
    with announcing_often(env) as used:
        assert used == str(ANNOUNCE_PROFILE) and env[PROFILES_VARS[0]] == used
    assert env == {'OTHER': 'x'}, 'restored: processes started later get the user environment'
    for name in PROFILES_VARS:
        own = {name: str(tmp_path / 'mine.xml')}
        with announcing_often(own) as used:
            assert used is None and own == {name: str(tmp_path / 'mine.xml')}
        assert own == {name: str(tmp_path / 'mine.xml')}
    empty = {PROFILES_VARS[0]: ''}
    with announcing_often(empty) as used:
        assert used == str(ANNOUNCE_PROFILE)
    assert empty == {PROFILES_VARS[0]: ''}
