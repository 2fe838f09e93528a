"""The five task scenes of the Point and Go paper."""
