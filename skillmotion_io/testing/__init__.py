"""Test helpers for SkillMotion assets, public for other implementations and tools.

:mod:`skillmotion_io.testing.strategies` holds hypothesis strategies; hypothesis is a
development dependency (the ``dev`` extra), so import that module only from tests. This
package itself imports nothing, and no other module of ``skillmotion_io`` imports it.
"""
