# Built-in strategies (surface detectors, split criteria, blending schemes) arrive with
# the two-scale issue; this directory is wired so that they slot in without core changes.
