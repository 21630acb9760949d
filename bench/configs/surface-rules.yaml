# The improved preset plus the surface rules (measured in docs/RESULTS.md, "Surface rules"):
# no trimming, PL-ICP lines only from the side the map has seen, free rays ending short of surfaces.
preset: improved
map: {free_margin: 0.03}
matcher: {trim_fraction: 0.0, visibility_probe: 1.5}
