"""The ``skillmotion`` command line."""
