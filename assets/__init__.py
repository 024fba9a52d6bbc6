"""The data files telemanip ships, installed as the package ``telemanip.assets``.

``puma560/``: the URDFs (``telemanip.model.urdf_builder`` writes them), the STL meshes and
the drive data URDF cannot carry (``drive.json``). ``anatomy/``: the cached distance grid of
the default abdomen (``python -m telemanip.model.distance_grid`` rebuilds it). The code finds
them through :func:`telemanip.model.asset_files.asset_root`, never by a path beside the source.
"""
