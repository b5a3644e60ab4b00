import json

import pytest

from skillmotion_io.core.errors import ProfileError
from skillmotion_io.embodiment_profiles import available_profiles, get_profile
from skillmotion_io.spec_resources import validator
from skillmotion_spec import PROFILE_DIR


def test_profiles_match_their_schema():
    for path in PROFILE_DIR.glob("*.json"):
        errors = list(validator("profile").iter_errors(json.loads(path.read_text())))
        assert not errors, (path.name, errors[:1])


def test_g1_profiles():
    assert set(available_profiles()) >= {"unitree_g1_29dof", "unitree_g1_23dof"}
    p29, p23 = get_profile("unitree_g1_29dof"), get_profile("unitree_g1_23dof")
    assert p29.num_joints == 29 and p23.num_joints == 23
    assert p23.joint_names == tuple(n for n in p29.joint_names if "wrist" not in n)
    assert (p29.lower < p29.upper).all()
    assert p29.joint_names[3] == "left_knee_joint" and p29.joint_names[12] == "waist_yaw_joint"
    assert ((p29.default_pose >= p29.lower) & (p29.default_pose <= p29.upper)).all()
    # the effort limit the trackers were trained with: hip_roll 139 N m (one MJCF caps it at 88)
    assert {j.name: j.effort_limit for j in p29.joints}["left_hip_roll_joint"] == 139.0


def test_unknown_profile_is_a_coded_error():
    with pytest.raises(ProfileError) as err:
        get_profile("../../etc/passwd")
    assert err.value.code == "SKM401"
