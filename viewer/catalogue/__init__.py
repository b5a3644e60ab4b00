"""The catalogue: a whole library in the browser (``skillmotion catalogue LIB -o DIR``).

A static site, opened from disk or any static file server, with no network at view time:
one card per asset (descriptors, gate evidence per tracker, quality flags from the motion
checks), an animated stick-figure preview from forward kinematics, faceted filters, and the
``skillmotion`` command for a selection. Modules: ``records`` (a card's fields), ``quality``
(the flags), ``preview`` (the figure's points), ``build`` (the site), ``cli``; the page itself
is ``static/`` (plain JavaScript drawing on a canvas, no third-party code).
"""
