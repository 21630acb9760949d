# the thirteenth session's improved preset with its smoother holding each pose weakly where the filter
# put it (section henhouse-prior of docs/RESULTS.md, "Thirteenth session"): its steps as they were then
preset: improved
smoother:
  prior_sigma: [3.0, 0.05]
  step_sigma: [0.01, 0.05, 0.0175]
