"""sources: motion sources other than files, turned into SkillMotion assets through the library's gate.

Two sources, each a subpackage:

- :mod:`skillmotion_sources.rl_policy`: a pretrained RL policy (default: the holosoma LOCO walking
  policy) rolled out in MuJoCo under seeded command schedules; ``skillmotion rollout``.
  It runs on the runner's scene, trackers and fall detector, through their public names.
- :mod:`skillmotion_sources.generative`: a small label-conditioned motion diffusion model, sampled
  with onnxruntime and numpy; ``skillmotion generate``. Importing it loads neither torch
  nor MuJoCo (levelling a sample onto the floor loads MuJoCo when it runs); its training
  script, :mod:`skillmotion_sources.generative.train`, needs the ``gen`` extra (torch).

Both enter a library the same way (:mod:`skillmotion_sources.source_intake`: job, admit, report), so a
rollout and a sample are admitted, committed and counted like each other and like a
converted clip. The package sits above ``skillmotion_io`` and the runner and below the
application layer; nothing in ``skillmotion_io``, ``composer`` or ``runner`` imports it.
This module imports nothing, so that importing one source does not load the other.
"""
