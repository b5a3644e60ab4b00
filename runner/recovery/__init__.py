"""Recovery from predicted falls: a supervisor that watches an episode step by step, takes the robot over
when a fall is predicted, and hands it back or replans the rest of the plan once it is stable.

* ``config``: the settings (predictor thresholds, confirmation rule, look-ahead, controller) and the
  ``RecoveryPolicy`` that holds them;
* ``state``: the robot's measured state, the plan's progress across replans, and the phases of the
  episode's one record;
* ``predict``: the fall predictor, its confirmation, and the look-ahead rollout;
* ``controllers``: who recovers: the tracker in control settling (``settle``), holosoma LOCO (``loco``),
  or the choice between them (``auto``);
* ``supervise``: the ``Supervisor``, one method per event; ``recover_jobs``: the runner's jobs that recover.

The runner's core (stepping, trackers, falls, logs, jobs, batch, execute, routing) never imports this
package: a routed episode without recovery is ``skillmotion_runner.routed``'s.
"""
