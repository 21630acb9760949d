"""The hot path: numba functions on plain arrays, each with a plain-NumPy twin in :mod:`.reference`.

Tiled grid layout shared by all kernels (see :mod:`coopslam.mapping.grid`):

- ``table``: int32 (ny_tiles, nx_tiles), tile id per tile of one particle's map, -1 = never written.
- ``data``: float32 (capacity, T, T, 6): per cell ``[log-odds, mean_dx, mean_dy, hits, dir_x, dir_y]``,
  where ``mean_dx/dy`` is the mean offset of the endpoints that hit the cell from the cell centre
  (metres) and ``dir_x/y`` the mean of the unit vectors from those endpoints to the laser that saw them
  (length 1 for a surface seen from one direction, shorter for one seen from several sides). A pool
  of 4 channels keeps no directions (``MapSet(directions=False)``, the default).
- ``stamp``: int32 (capacity, T, T): update marker, so a cell changes at most once per inserted scan.
- ``geom``: float64 (4,) = ``(origin_x, origin_y, resolution, tile_shift)``; cell (0, 0) of the table has
  its lower-left corner at the origin; ``T = 1 << tile_shift``.
"""
