"""What a study asks of its participants: protocol presets (data a lab edits),
counterbalanced system orders, the questionnaires, and each participant's plan of steps."""
