# the improved preset with its smoother holding each pose weakly where the filter put it
# (smoother.prior_sigma; docs/RESULTS.md, "Thirteenth session")
preset: improved
smoother:
  prior_sigma: [3.0, 0.05]
