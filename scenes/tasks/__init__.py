"""The five task scenes of the Point and Go paper, and free practice for the tutorials."""
