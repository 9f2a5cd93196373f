"""Drake LeafSystems of the fall diagram."""
