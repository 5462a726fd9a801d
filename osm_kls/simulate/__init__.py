"""The point cloud a plan will give: virtual laser scanning along its walks, in 3D.

:mod:`.scene3d` extrudes the plan's scene from its OSM heights, :mod:`.scanners` reads the
scanner models (TOML), :mod:`.rays` casts the pulses of every session's walk with Embree,
:mod:`.cloud` writes them to ``points.laz`` and :mod:`.quality` sums them per façade segment.
"""
