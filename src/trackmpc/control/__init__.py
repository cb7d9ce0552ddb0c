"""Controllers: the tracking-law seam (:mod:`~trackmpc.control.law`), the safety supervisor every
controller runs inside, the NMPC of the paper, the baseline trackers and the registry of names."""
