"""The recorder's default topics: the contract, any camera or only the given ones."""

from softarm_control.bags.topics import FIXED, is_default_topic
from softarm_msgs import names


def test_contract_topics_are_recorded_by_default():
    for topic in (names.JOINT_STATES, names.MOTOR_COMMAND, names.PRESSURE_COMMAND,
                  names.JOINT_COMMAND, names.DIAGNOSTICS, names.visual_point('hand'),
                  names.sim_point('target'), names.image_raw('left'), names.camera_info('left'),
                  names.camera_pose('right'), names.pixel_point('right', 'wrist')):
        assert is_default_topic(topic) and is_default_topic('/' + topic), topic
    assert len(FIXED) == len(set(FIXED))


def test_others_are_not():
    for topic in (names.CLOCK, names.annotated_image('left'), 'rosout', 'camera/left/foo',
                  'camera/left/image_raw/compressed', 'chatter'):
        assert not is_default_topic(topic), topic


def test_camera_restriction():
    assert is_default_topic(names.image_raw('left'), cameras=['left'])
    assert not is_default_topic(names.image_raw('right'), cameras=['left'])
    assert is_default_topic(names.JOINT_STATES, cameras=['left'])
