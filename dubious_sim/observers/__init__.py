"""What observers see and infer: visibility, beliefs, scores."""
