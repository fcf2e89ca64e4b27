//! Distance-based thresholding (paper V.B).
