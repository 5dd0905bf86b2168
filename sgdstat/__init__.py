"""sgdstat: statistical calibration of microfacet BRDFs (Bagher et al. 2012 SGD, Beckmann, GGX)."""

__version__ = "0.1.0"
