"""Skill labels guessed from dataset file names, and that the planner resolves them."""

from __future__ import annotations

import pytest

from skillmotion_composer.planner import OfflinePlanner, Vocabulary, plan_from_labels
from skillmotion_io.motion.normalize import label_from_name, singular

MOCAP_NAMES = [
    ("walk1_subject1", "walk"),
    ("fallAndGetUp1_subject1", "fall and get up"),
    ("fightAndSports1_subject4", "fight and sports"),
    ("dance2_subject3", "dance"),
    ("jumps1_subject1", "jump"),
]


@pytest.mark.parametrize(("stem", "label"), MOCAP_NAMES)
def test_take_and_subject_numbers_camel_case_and_plurals(stem, label):
    got, aliases = label_from_name(stem)
    assert got == label
    assert stem in aliases  # the file's own name stays findable


@pytest.mark.parametrize(("stem", "category", "label"), [
    # names of the shared clips (gmt, holosoma, ASAP, kimodo, TWIST2, g1_moves): their labels are kept
    ("walk_stand", None, "walk"),
    ("airkick_stand", None, "airkick"),
    ("dance_waltz", None, "dance waltz"),
    ("sub3_largebox_003_mj_w_obj", None, "largebox"),
    ("0-motions_raw_tairantestbed_smpl_video_single_foot_balance_level2_filter_amass", None, "single foot balance"),
    ("0-motions_raw_tairantestbed_smpl_video_step_forward_forward_level1_filter_amass", None, "step forward"),
    ("0-motions_raw_tairantestbed_smpl_video_SpiderMan_level2_amass", None, "spider man"),
    ("output_jumpjack", None, "jumpjack"),
    ("0807_yanjie_walk_010", None, "walk"),
    ("B_HandsChop", None, "hands chop"),
    ("J_ShortDance13_SingleLadies", "dance", "dance"),
    ("M_Move10", "karate", "karate"),
])
def test_labels_of_shared_clip_names_are_kept(stem, category, label):
    assert label_from_name(stem, category)[0] == label


def test_join_words_are_no_aliases_of_their_own():
    label, aliases = label_from_name("fallAndGetUp1_subject1")
    assert label == "fall and get up"
    assert "and" not in aliases and "up" not in aliases and "fall" in aliases


@pytest.mark.parametrize(("stem", "label"), [
    ("walk_s02", "walk"), ("sub3_squat", "squat"), ("kick_take2", "kick"), ("wave_trial_3", "wave"),
    ("run_subject_12", "run"), ("take_off", "take off"),  # an identifier word without a number is a word
])
def test_identifiers(stem, label):
    assert label_from_name(stem)[0] == label


@pytest.mark.parametrize(("word", "expected"), [
    ("jumps", "jump"), ("kicks", "kick"), ("punches", "punch"), ("lunges", "lunge"), ("airkicks", "airkick"),
    ("sports", "sports"), ("stairs", "stairs"), ("dress", "dress"), ("cross", "cross"), ("pass", "pass"),
    ("bus", "bus"), ("basis", "basis"), ("hands", "hands"), ("woods", "woods"),
])
def test_plurals_fold_only_onto_motion_words(word, expected):
    assert singular(word) == expected


def test_planner_resolves_the_labels():
    vocab = Vocabulary.from_entries([label_from_name(stem) for stem, _ in MOCAP_NAMES])
    assert set(vocab.labels) == {label for _, label in MOCAP_NAMES}
    plan = OfflinePlanner().plan("walk, then fall and get up and jumps, then fight and sports twice", vocab)
    assert plan.labels == ["walk", "fall and get up", "jump", "fight and sports", "fight and sports"]
    assert not plan.warnings
    assert plan_from_labels("walk,fall and get up,dance", vocab).labels == ["walk", "fall and get up", "dance"]
