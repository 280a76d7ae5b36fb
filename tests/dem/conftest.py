"""DEM reference tests.

Tests that start LIGGGHTS carry ``@pytest.mark.liggghts``; each takes seconds on two cores.
They need ``/usr/bin/liggghts`` (``apt-get install -y liggghts``) and fail, with that hint,
where it is missing. Small scenes live in ``dem_scenes.py``.
"""
