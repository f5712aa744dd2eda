"""Physics and hardware definitions shared by the world and the onboard software (issue 15)."""
