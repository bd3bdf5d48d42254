"""The synthetic studio (issue 4): subjects, motions, cameras, rendering, ground truth."""
