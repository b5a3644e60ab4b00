"""runner: executes SkillMotion assets on a simulated Unitree G1 in MuJoCo through pretrained trackers.

An episode (:mod:`skillmotion_runner.execute`) builds the G1 scene with a floor and PD actuators
(:mod:`skillmotion_runner.scene`), turns the asset into a reference (:mod:`skillmotion_runner.reference`) and lets a tracker
(:mod:`skillmotion_runner.trackers`: TWIST2, the holosoma policies, declarative specs, PD and kinematic
baselines) produce joint targets at the control rate, judging falls against the reference (:mod:`skillmotion_runner.falls`) and recording
metrics, events and the executed state to MCAP and Rerun (:mod:`skillmotion_runner.logs`). Runs go through
picklable jobs (:mod:`skillmotion_runner.jobs`) so batches share the project's executor, and ``skillmotion run``
(:mod:`skillmotion_runner.cli`) is the command. The runner also implements, through entry points, the admission
gate's trackability check (:mod:`skillmotion_runner.trackability`) and the composer's transition verifier
(:mod:`skillmotion_runner.mujoco_verifier`). It imports nothing from the composer, nor from the motion sources
(``sources``), which use it through its public names.
"""
