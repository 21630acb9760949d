# the improved preset without learning the wheel odometry's scale (section "The wheel odometry's scale,
# learnt from the matches" of docs/RESULTS.md, its runs over filter seeds)
preset: improved
filter:
  odometry_scale: false
