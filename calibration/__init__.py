"""Camera models, frames and SE(3), and the calibration procedures that fill them."""
