//! Reprojection figures, alignment of reconstructions to ground truth, statistical floors.
