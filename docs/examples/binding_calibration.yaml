# F [N] = gain * (raw [V] - offset [V])
channels:
  left_fx:
    gain: 250.0
    offset: 0.012
  left_fy:
    gain: 250.0
    offset: -0.004
  left_fz:
    gain: 500.0
    offset: 0.02
  right_fx:
    gain: 250.0
    offset: 0.008
  right_fy:
    gain: 250.0
    offset: 0.001
  right_fz:
    gain: 500.0
    offset: -0.015
