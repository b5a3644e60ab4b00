"""Taking motion into a library: the admission gate, the conversion job and its report, asset files taken in
through the gate, duplicate fingerprints and a user's alias file.

The source formats themselves are read by :mod:`skillmotion_io.converters`; this package runs them over
many files and decides what enters the library.
"""
