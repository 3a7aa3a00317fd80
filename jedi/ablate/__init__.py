"""`jedi ablate`: a grid of variants × games × seeds, each cell one `jedi fit`, run locally or on a Ray cluster."""
