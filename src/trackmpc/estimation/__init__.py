"""Everything that estimates slip: the online estimators (the paper's Levenberg-Marquardt window
and an EKF), the divergence guard, offline identification from a log and the prior it writes."""
