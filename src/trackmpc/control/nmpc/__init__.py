"""The NMPC tracking law of the paper (Sec. 2.3): its optimal-control problem, settings and the
controller that wraps it in the supervisor."""
