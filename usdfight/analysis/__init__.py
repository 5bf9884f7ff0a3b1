"""Capture analysis: foot contacts, segmentation, classification, pose clustering, the action graph and the offense/defense table (paper sections 3 and 5.4)."""
