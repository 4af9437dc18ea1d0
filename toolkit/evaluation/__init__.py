"""OPE evaluation: reads result files and ground truth only (never a tracker), as pytracking's analysis does."""
