"""The hot path: numba functions on plain arrays, each with a plain-NumPy twin in :mod:`.reference`.

- :mod:`.grid`: cell access and scan insertion; :mod:`.scoring`: GMapping's scan likelihood;
  :mod:`.correspond`: the nearest cell means and lines ICP pairs points with.
- One module per scan matcher: :mod:`.plicp` (point-to-line ICP), :mod:`.icp` (point-to-point),
  :mod:`.hillclimb` (GMapping's); :mod:`.match` runs the one a matcher's code names, for one map or
  for every particle at once; :mod:`.params` names the entries of their parameter vector.
- :mod:`.correlative`: the correlative window search of the laser odometry; :mod:`.branchbound`: the
  loop search's branch and bound over a max-pooled pyramid; :mod:`.posegraph`: the pose graph's normal
  equations.

Every kernel releases the GIL (``nogil``): the back end adds its nodes on a thread of its own while the
filter runs (:mod:`coopslam.posegraph.background`), and a loop search runs its candidates on threads.

Tiled grid layout shared by all kernels (see :mod:`coopslam.mapping.grid`):

- ``table``: int32 (ny_tiles, nx_tiles), tile id per tile of one particle's map, -1 = never written.
- ``data``: float32 (capacity, T, T, 4): per cell ``[log-odds, mean_dx, mean_dy, hits]``, where
  ``mean_dx/dy`` is the mean offset of the endpoints that hit the cell from the cell centre (metres).
- ``stamp``: int32 (capacity, T, T): update marker, so a cell changes at most once per inserted scan.
- ``geom``: float64 (4,) = ``(origin_x, origin_y, resolution, tile_shift)``; cell (0, 0) of the table has
  its lower-left corner at the origin; ``T = 1 << tile_shift``.
"""
