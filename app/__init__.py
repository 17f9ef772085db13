"""seampath station application."""
