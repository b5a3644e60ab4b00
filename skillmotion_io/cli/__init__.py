"""skillmotion_io's own commands (registered through the ``skillmotion.commands`` entry points) and the
conventions every command shares (:mod:`skillmotion_io.cli.common`)."""
