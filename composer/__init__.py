"""composer: turns an instruction and a library of admitted skill assets into one executable sequence.

The planner (:mod:`skillmotion_composer.planner`, over :mod:`skillmotion_composer.plan`, :mod:`skillmotion_composer.vocabulary`,
:mod:`skillmotion_composer.offline` and :mod:`skillmotion_composer.llm`) fixes the ordered labels; the later stages pick a
clip for each label, align each successor's planar position and heading to its predecessor, score
every boundary by its state mismatch (:mod:`skillmotion_composer.cost`), choose entry frames where the robot is
supported (:mod:`skillmotion_composer.entry`) and join the clips by a quintic seam or a standing bridge
(:mod:`skillmotion_composer.seams`, :mod:`skillmotion_composer.choreo`), or by one of the baselines (direct switching, cubic
Hermite, fixed standing bridge, motion matching). The result is a SkillMotion asset of its own, with
the plan and every boundary recorded in its composition metadata, validated like any other asset.
It reads the library through ``skillmotion_io`` and imports no simulator: checking candidate
transitions by simulation (:mod:`skillmotion_composer.transition_verifier`) goes through an entry-point group that the
runner implements.
"""
