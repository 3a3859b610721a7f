"""The plant parts, one module each; every module here is imported by
:mod:`exosmc.plant.registry` and registers its part: adding a part is adding one file here."""
