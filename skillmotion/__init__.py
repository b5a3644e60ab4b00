"""skillmotion: the application layer, above the composer, the runner and the sources.

- :mod:`skillmotion.cli`: the ``skillmotion`` command. Its subcommands come from the
  ``skillmotion.commands`` entry-point group alone; each package registers its own.
- :mod:`skillmotion.pipeline`: the steps that combine layers, as Python functions
  (convert into a library, add the standing asset, the RL-policy and generative
  sources, compose, run a reference), for the commands below and for scripts.
- :mod:`skillmotion.compose_cmd`: ``skillmotion compose``, the composer's command
  plus ``--run`` (the runner executes the result).
- :mod:`skillmotion.demo`: ``skillmotion demo``.

No command calls another through an argument list: they share these functions.
Nothing below this package imports it.
"""
