"""Pure hair algorithms: numpy arrays in, numpy arrays out (frame H, millimetres)."""
