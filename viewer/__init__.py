"""viewer: replay assets, composed sequences and runs in Rerun, and render them headless (``skillmotion view``).

Modules: ``sources`` (what PATH is), ``scene`` (meshes and forward kinematics), ``asset_view``,
``composition_view``, ``run_view`` (what each kind logs), ``build`` (one recording, or two side by
side), ``blueprints`` (the stored layout), ``screenshot`` (PNG from the headless viewer), ``cli``.
Depends on runner (mesh loading, MCAP reader) and skillmotion_io; nothing below imports it.
"""
