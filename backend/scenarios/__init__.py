"""Headless scenario episodes (``parkour sim``): the paper's simulations (Fig. 6, S7, S9, S10) on
the simulated world, in oracle mode or through the product pipeline."""
